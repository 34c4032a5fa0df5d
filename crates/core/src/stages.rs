//! Indenter motion: a list of stages, each at a constant velocity until a depth is reached or a
//! duration has elapsed (loading, holding, unloading).

/// One motion stage.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Stage {
    /// Velocity into the surface, Å/ps (negative: withdrawing).
    pub velocity_a_per_ps: f64,
    /// What ends the stage.
    pub until: StageEnd,
}

/// What ends a stage.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum StageEnd {
    /// The depth (Å) is reached (from above when loading, from below when unloading).
    Depth(f64),
    /// The stage has lasted this long, ps.
    Duration(f64),
}

/// The motion of the indenter over all stages.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Motion {
    stages: Vec<Stage>,
    current: usize,
    stage_time: f64,
    /// Current depth, Å (displacement from first contact with the undeformed surface).
    pub depth_a: f64,
}

impl Motion {
    /// Starts at depth 0 with the first stage.
    pub fn new(stages: Vec<Stage>) -> Self {
        Motion { stages, current: 0, stage_time: 0.0, depth_a: 0.0 }
    }

    /// True when every stage is done.
    pub fn finished(&self) -> bool {
        self.current >= self.stages.len()
    }

    /// Index of the current stage (= number of stages when finished).
    pub fn stage_index(&self) -> usize {
        self.current
    }

    /// Velocity of the current stage, Å/ps (0 when finished).
    pub fn velocity(&self) -> f64 {
        self.stages.get(self.current).map_or(0.0, |s| s.velocity_a_per_ps)
    }

    /// Advances by `dt` ps; a depth target is met exactly (the last move is shortened), and
    /// finished stages hand over to the next one. Returns the depth after the move, Å.
    pub fn advance(&mut self, dt: f64) -> f64 {
        let mut left = dt;
        while left > 0.0 && !self.finished() {
            let s = self.stages[self.current];
            let v = s.velocity_a_per_ps;
            match s.until {
                StageEnd::Duration(t) => {
                    let take = left.min(t - self.stage_time);
                    self.depth_a += v * take;
                    self.stage_time += take;
                    left -= take;
                    if self.stage_time >= t * (1.0 - 1e-12) {
                        self.next_stage();
                    }
                }
                StageEnd::Depth(target) => {
                    let remaining = target - self.depth_a;
                    if v == 0.0 || remaining * v <= 0.0 {
                        // already there (or moving away: a stage that cannot end is refused by
                        // validation); count as done
                        self.next_stage();
                        continue;
                    }
                    let t_needed = remaining / v;
                    if t_needed <= left * (1.0 + 1e-12) {
                        // a step that reaches a depth target ends there (keeps targets exact);
                        // the next stage starts with the next step
                        self.depth_a = target;
                        self.next_stage();
                        left = 0.0;
                    } else {
                        self.depth_a += v * left;
                        self.stage_time += left;
                        left = 0.0;
                    }
                }
            }
        }
        self.depth_a
    }

    /// Total time the stages take from the current depth (at the start of the first stage), ps
    /// (for progress and step counts).
    pub fn total_duration(&self) -> f64 {
        let mut depth = self.depth_a;
        let mut t = 0.0;
        for s in &self.stages {
            match s.until {
                StageEnd::Duration(d) => {
                    t += d;
                    depth += s.velocity_a_per_ps * d;
                }
                StageEnd::Depth(target) => {
                    if s.velocity_a_per_ps != 0.0 {
                        t += ((target - depth) / s.velocity_a_per_ps).max(0.0);
                    }
                    depth = target;
                }
            }
        }
        t
    }

    fn next_stage(&mut self) {
        self.current += 1;
        self.stage_time = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load_hold_unload() -> Motion {
        Motion::new(vec![
            Stage { velocity_a_per_ps: 0.72, until: StageEnd::Depth(10.0) },
            Stage { velocity_a_per_ps: 0.0, until: StageEnd::Duration(2.0) },
            Stage { velocity_a_per_ps: -0.72, until: StageEnd::Depth(0.0) },
        ])
    }

    #[test]
    fn loading_holding_unloading_hit_their_targets() {
        let mut m = load_hold_unload();
        assert!((m.total_duration() - (10.0 / 0.72 * 2.0 + 2.0)).abs() < 1e-9);
        let dt = 0.002;
        let mut max_depth: f64 = 0.0;
        let mut steps = 0;
        while !m.finished() {
            max_depth = max_depth.max(m.advance(dt));
            steps += 1;
            assert!(steps < 100_000);
        }
        assert_eq!(max_depth, 10.0, "the depth target is met exactly");
        assert!(m.depth_a.abs() < 1e-12);
        // 13.889 ps + 2 ps + 13.889 ps at 2 fs
        assert!((steps as f64 - m.total_duration() / dt).abs() <= 3.0, "{steps}");
    }

    #[test]
    fn hold_keeps_the_depth() {
        let mut m = load_hold_unload();
        while m.stage_index() == 0 {
            m.advance(0.01);
        }
        let d = m.depth_a;
        for _ in 0..300 {
            m.advance(0.01);
            if m.stage_index() == 1 {
                assert_eq!(m.depth_a, d);
            }
        }
        assert_eq!(m.stage_index(), 2);
    }
}
