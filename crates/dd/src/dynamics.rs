//! Dislocations and their motion: Peach–Koehler glide force f = b s·(σ̂ + Σ_{j≠i} σ̃ʲ)·m on the
//! slip plane, linear drag v = f/B with a speed cap, point obstacles, annihilation of opposite
//! dislocations on one plane, exits through free surfaces, and 2D Frank–Read point sources that
//! emit a dipole after their resolved shear stress has exceeded their strength for their
//! nucleation time.

use crate::field::{FieldSum, Isotropic};
use nanoindent_core::units::{EV_PER_A2_TO_N_PER_M, M_PER_S_TO_A_PER_PS};
use nanoindent_core::{SlipSystem, Sym2, Vec2};

/// Where a dislocation is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum State {
    /// In the continuum, gliding.
    Dd,
    /// Left the body through a free surface: fixed just outside it, its field still makes the
    /// surface step.
    Exited,
    /// Represented by the atoms of the MD region (its field is not added).
    Md,
}

impl State {
    /// The name used in output files.
    pub fn name(&self) -> &'static str {
        match self {
            State::Dd => "dd",
            State::Exited => "exited",
            State::Md => "md",
        }
    }
}

/// One edge dislocation.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Dislocation {
    /// Identifier, unique in a run.
    pub id: u64,
    /// Core position, Å.
    pub x: Vec2,
    /// Slip system index (0°, 60°, 120°).
    pub slip: usize,
    /// Sign of the Burgers vector: b = sign · |b| · s.
    pub sign: f64,
    /// +1: the branch cut (the slipped part of the plane) lies behind the core along −s; −1:
    /// ahead, along +s.
    pub cut: f64,
    /// State.
    pub state: State,
    /// Held in place (still feeling its force) until this time, ps.
    pub release_ps: f64,
    /// Glide force of the last step along s, per unit line length, eV/Å² (× 16.02 = N/m).
    pub glide_force: f64,
    /// Pinned at an obstacle in the last step.
    pub pinned: bool,
}

/// A point obstacle: dislocations of any slip system whose plane passes within half a plane
/// spacing of it stop there unless their resolved shear stress exceeds `strength`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Obstacle {
    /// Position, Å.
    pub x: Vec2,
    /// Strength τ_obs, eV/Å² (2D stress of the layer).
    pub strength: f64,
}

/// A Frank–Read point source on one slip plane.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Source {
    /// Position, Å.
    pub x: Vec2,
    /// Slip system index.
    pub slip: usize,
    /// Strength τ_nuc, eV/Å² (2D stress of the layer).
    pub strength: f64,
    /// Time the resolved shear stress must stay above the strength, ps.
    pub nucleation_ps: f64,
    /// Time spent above the strength so far, ps.
    pub timer_ps: f64,
}

/// Drag and speed cap.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mobility {
    /// Drag coefficient B, Pa·s.
    pub drag_pa_s: f64,
    /// Layer thickness converting the 2D force per length to 3D, Å.
    pub thickness_a: f64,
    /// Largest glide speed, Å/ps.
    pub speed_cap_a_per_ps: f64,
}

impl Mobility {
    /// Glide velocity along s for a glide force `f` (eV/Å² per layer), Å/ps, capped.
    pub fn velocity(&self, f: f64) -> f64 {
        // the force per unit length of one layer over its thickness: f (N/m) = b τ with τ the
        // 3D shear stress; v = f / B
        let f_n_per_m = f * EV_PER_A2_TO_N_PER_M / self.thickness_a;
        let v = f_n_per_m / self.drag_pa_s * M_PER_S_TO_A_PER_PS;
        v.clamp(-self.speed_cap_a_per_ps, self.speed_cap_a_per_ps)
    }
}

/// The body's rectangle and which of its edges are free surfaces (the others hold dislocations
/// back: they stop one Burgers vector inside).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Body {
    /// Lower-left corner, Å.
    pub lo: Vec2,
    /// Upper-right corner, Å.
    pub hi: Vec2,
    /// Free left, right, bottom, top edges.
    pub free: [bool; 4],
    /// A rectangle (lower-left, upper-right corner, Å) that the dipoles emitted by sources must
    /// not reach: a member whose way out from its source enters it stops at its border (a
    /// coupled model's MD region with a margin). The glide of dislocations into it is the
    /// caller's to hold.
    pub no_birth: Option<[Vec2; 2]>,
}

/// What happened in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Events {
    /// Dislocations that left through a free surface.
    pub exits: usize,
    /// Pairs annihilated.
    pub annihilations: usize,
    /// Dipoles nucleated.
    pub nucleations: usize,
}

/// An exit or an annihilation, as the run's log reports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Happening {
    /// Dislocation `id` left through a free surface at `at` (Å).
    Exited {
        /// Its id.
        id: u64,
        /// Where it crossed the surface, Å.
        at: Vec2,
    },
    /// Dislocations `ids` annihilated each other at `at` (Å, the midpoint).
    Annihilated {
        /// Their ids.
        ids: (u64, u64),
        /// The midpoint of the pair, Å.
        at: Vec2,
    },
}

/// All dislocations of a model with their medium, sources and obstacles.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Dislocations {
    /// The elastic medium of the fields.
    pub medium: Isotropic,
    /// |b| = r0, Å.
    pub burgers_a: f64,
    /// Slip-plane spacing, Å (planes closer than half of it count as one).
    pub plane_spacing_a: f64,
    /// The three slip systems.
    pub systems: [SlipSystem; 3],
    /// The dislocations (in creation order; annihilated ones are removed).
    pub list: Vec<Dislocation>,
    /// Point obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Point sources.
    pub sources: Vec<Source>,
    /// Opposite dislocations on one plane closer than this annihilate, Å.
    pub annihilation_a: f64,
    next_id: u64,
    /// The summed fields of the current step (scratch of `step`).
    sum: FieldSum,
    /// Exits and annihilations of the steps since the caller last took them (`std::mem::take`).
    #[serde(skip)]
    pub happened: Vec<Happening>,
}

impl Dislocations {
    /// An empty set for a lattice of spacing `r0_a` (|b| = r0, plane spacing √3/2 r0).
    pub fn new(medium: Isotropic, r0_a: f64) -> Self {
        Dislocations {
            medium,
            burgers_a: r0_a,
            plane_spacing_a: 0.5 * 3f64.sqrt() * r0_a,
            systems: [SlipSystem::new(0.0), SlipSystem::new(60.0), SlipSystem::new(120.0)],
            list: Vec::new(),
            obstacles: Vec::new(),
            sources: Vec::new(),
            annihilation_a: 6.0 * r0_a,
            next_id: 0,
            sum: FieldSum::default(),
            happened: Vec::new(),
        }
    }

    /// Adds a dislocation in the continuum; returns its id.
    pub fn add(&mut self, x: Vec2, slip: usize, sign: f64, cut: f64, release_ps: f64) -> u64 {
        assert!(slip < 3 && (sign == 1.0 || sign == -1.0) && (cut == 1.0 || cut == -1.0));
        let id = self.next_id;
        self.next_id += 1;
        self.list.push(Dislocation {
            id,
            x,
            slip,
            sign,
            cut,
            state: State::Dd,
            release_ps,
            glide_force: 0.0,
            pinned: false,
        });
        id
    }

    /// Slip direction and signed Burgers magnitude with which dislocation `d`'s field is
    /// evaluated (its cut along −s there).
    #[inline]
    fn frame(&self, d: &Dislocation) -> (Vec2, f64) {
        (self.systems[d.slip].s * d.cut, d.sign * d.cut * self.burgers_a)
    }

    /// The summed infinite-medium stress fields of every dislocation that has one (in the
    /// continuum or exited), gathered for evaluation at many points; at a core `FieldSum::stress`
    /// is the stress of the others, as a dislocation's own stress vanishes there.
    pub fn field_sum(&self, out: &mut FieldSum) {
        out.reset(&self.medium, &self.systems.map(|s| s.s));
        for d in self.list.iter().filter(|d| d.state != State::Md) {
            out.push(d.slip, d.x, self.medium.d(d.sign * self.burgers_a));
        }
    }

    /// The summed infinite-medium displacement at `x`, Å.
    pub fn tilde_displacement(&self, x: Vec2) -> Vec2 {
        self.list
            .iter()
            .filter(|d| d.state != State::Md)
            .map(|d| self.displacement_of(d, x))
            .fold(Vec2::ZERO, |a, u| a + u)
    }

    /// The infinite-medium displacement of dislocation `d` alone at `x`, Å.
    pub fn displacement_of(&self, d: &Dislocation, x: Vec2) -> Vec2 {
        let (dir, b) = self.frame(d);
        self.medium.displacement(d.x, dir, b, x)
    }

    /// Total Burgers vector of the dislocations in the continuum and exited, Å.
    pub fn total_burgers(&self) -> Vec2 {
        self.list
            .iter()
            .filter(|d| d.state != State::Md)
            .fold(Vec2::ZERO, |a, d| a + self.systems[d.slip].s * (d.sign * self.burgers_a))
    }

    /// Where the caller must supply the hat stress for `step`: the cores of the dislocations in
    /// the continuum (in list order), then the sources.
    pub fn query_points(&self, out: &mut Vec<Vec2>) {
        out.clear();
        out.extend(self.list.iter().filter(|d| d.state == State::Dd).map(|d| d.x));
        out.extend(self.sources.iter().map(|s| s.x));
    }

    /// Resolved shear stress s·σ·m on slip system `slip`, eV/Å².
    pub fn resolved(&self, sigma: Sym2, slip: usize) -> f64 {
        let sys = &self.systems[slip];
        sys.s.dot(sigma.dot(sys.m))
    }

    /// One step of `dt` ps at time `t_ps` with the hat stress `hat` at the `query_points`:
    /// forces, glide (held, pinned, capped), exits, annihilation, nucleation.
    pub fn step(&mut self, t_ps: f64, dt: f64, hat: &[Sym2], mobility: &Mobility, body: &Body) -> Events {
        let needed = self.list.iter().filter(|d| d.state == State::Dd).count() + self.sources.len();
        assert_eq!(hat.len(), needed, "one hat stress per dislocation in the continuum and per source");
        let mut events = Events::default();
        // forces at the positions of the start of the step
        let mut sum = std::mem::take(&mut self.sum);
        self.field_sum(&mut sum);
        let mut q = 0;
        let mut moves = Vec::with_capacity(self.list.len());
        for k in 0..self.list.len() {
            let d = self.list[k];
            if d.state != State::Dd {
                moves.push(0.0);
                continue;
            }
            let sigma = hat[q] + sum.stress(d.x);
            q += 1;
            let f = d.sign * self.burgers_a * self.resolved(sigma, d.slip);
            self.list[k].glide_force = f;
            moves.push(if t_ps < d.release_ps { 0.0 } else { mobility.velocity(f) * dt });
        }
        let source_stress: Vec<f64> =
            self.sources.iter().enumerate().map(|(j, s)| self.resolved(hat[q + j] + sum.stress(s.x), s.slip)).collect();
        self.sum = sum;
        // glide
        for (k, &dx) in moves.iter().enumerate() {
            let d = self.list[k];
            if d.state != State::Dd {
                continue;
            }
            self.list[k].pinned = false;
            if dx == 0.0 {
                continue;
            }
            let s = self.systems[d.slip].s;
            let tau = (d.glide_force / self.burgers_a).abs();
            let mut travel = dx;
            // the first obstacle on the way that holds
            for o in &self.obstacles {
                let r = o.x - d.x;
                if r.dot(s.perp()).abs() < 0.5 * self.plane_spacing_a && tau < o.strength {
                    let along = r.dot(s);
                    // ahead (or already there, to round-off) and nearer than the step's end
                    if along * dx.signum() > -1e-9 && along.abs() < travel.abs() {
                        travel = along;
                        self.list[k].pinned = true;
                    }
                }
            }
            let to = d.x + s * travel;
            match crossing(body, d.x, to, self.burgers_a) {
                Crossing::Inside => self.list[k].x = to,
                Crossing::Free(at) => {
                    self.happened.push(Happening::Exited { id: d.id, at });
                    // just outside the surface, one Burgers vector beyond the crossing
                    self.list[k].x = at + s * (self.burgers_a * travel.signum());
                    self.list[k].state = State::Exited;
                    self.list[k].glide_force = 0.0;
                    events.exits += 1;
                }
                Crossing::Held(at) => self.list[k].x = at,
            }
        }
        events.annihilations = self.annihilate();
        // sources
        for (j, &tau) in source_stress.iter().enumerate() {
            let src = &mut self.sources[j];
            if tau.abs() < src.strength {
                src.timer_ps = 0.0;
                continue;
            }
            src.timer_ps += dt;
            if src.timer_ps >= src.nucleation_ps {
                src.timer_ps = 0.0;
                let (x, slip, strength) = (src.x, src.slip, src.strength);
                // the dipole spacing at which its attraction b D / L balances the strength
                let half = 0.5 * self.medium.d(self.burgers_a) / strength;
                let s = self.systems[slip].s;
                let sign = tau.signum();
                // both cuts along −s: the slip lies between the two
                for (way, member_sign) in [(s, sign), (-s, -sign)] {
                    if self.emit(x, x + way * half, slip, member_sign, t_ps, body) {
                        events.exits += 1;
                    }
                }
                events.nucleations += 1;
            }
        }
        events
    }

    /// Adds one member of a dipole that a source at `from` emits towards `to` (cut along −s):
    /// where its way out enters the body's `no_birth` rectangle it stops at the border; where it
    /// crosses a free edge it exits there at once (one Burgers vector outside, as a gliding
    /// dislocation does, and true is returned); near a held edge it stops a Burgers vector inside.
    fn emit(&mut self, from: Vec2, to: Vec2, slip: usize, sign: f64, t_ps: f64, body: &Body) -> bool {
        let to = match body.no_birth {
            Some([lo, hi]) => from + (to - from) * entry(from, to, lo, hi).unwrap_or(1.0),
            None => to,
        };
        let id = self.add(to, slip, sign, 1.0, t_ps);
        let k = self.list.len() - 1;
        match crossing(body, from, to, self.burgers_a) {
            Crossing::Inside => false,
            Crossing::Free(at) => {
                self.happened.push(Happening::Exited { id, at });
                let way = (to - from) * (1.0 / (to - from).length());
                self.list[k].x = at + way * self.burgers_a;
                self.list[k].state = State::Exited;
                true
            }
            Crossing::Held(at) => {
                self.list[k].x = at;
                false
            }
        }
    }

    /// Removes pairs of opposite dislocations on one plane closer than the annihilation
    /// distance; returns the number of pairs.
    fn annihilate(&mut self) -> usize {
        let n = self.list.len();
        let mut gone = vec![false; n];
        let mut pairs = 0;
        for i in 0..n {
            let a = self.list[i];
            if gone[i] || a.state != State::Dd {
                continue;
            }
            let s = self.systems[a.slip].s;
            for j in i + 1..n {
                let b = self.list[j];
                if gone[j] || b.state != State::Dd || b.slip != a.slip || b.sign == a.sign {
                    continue;
                }
                let r = b.x - a.x;
                if r.dot(s.perp()).abs() < 0.5 * self.plane_spacing_a && r.dot(s).abs() < self.annihilation_a {
                    self.happened.push(Happening::Annihilated { ids: (a.id, b.id), at: a.x + r * 0.5 });
                    gone[i] = true;
                    gone[j] = true;
                    pairs += 1;
                    break;
                }
            }
        }
        if pairs > 0 {
            let mut k = 0;
            self.list.retain(|_| {
                k += 1;
                !gone[k - 1]
            });
        }
        pairs
    }
}

enum Crossing {
    Inside,
    /// Crossed a free edge at this point.
    Free(Vec2),
    /// Reached a held edge at this point.
    Held(Vec2),
}

/// The fraction of the segment `from`–`to` at which it enters the open rectangle `lo`–`hi`
/// (0 if it starts inside), or `None` if it does not.
fn entry(from: Vec2, to: Vec2, lo: Vec2, hi: Vec2) -> Option<f64> {
    let d = to - from;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for axis in 0..2 {
        let (p, v, a, b) = (from[axis], d[axis], lo[axis], hi[axis]);
        if v == 0.0 {
            if p <= a || p >= b {
                return None;
            }
        } else {
            let (ta, tb) = ((a - p) / v, (b - p) / v);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    (t0 < t1).then_some(t0)
}

/// Whether the segment `from`–`to` leaves the body (free edges) or comes closer than `inset` to
/// a held edge, and where.
fn crossing(body: &Body, from: Vec2, to: Vec2, inset: f64) -> Crossing {
    let d = to - from;
    let mut best: Option<(f64, usize)> = None;
    let held = |k: usize| if body.free[k] { 0.0 } else { inset };
    let edges = [
        (0, body.lo.x + held(0), false),
        (0, body.hi.x - held(1), true),
        (1, body.lo.y + held(2), false),
        (1, body.hi.y - held(3), true),
    ];
    for (k, &(axis, at, upper)) in edges.iter().enumerate() {
        let (p, v) = (from[axis], d[axis]);
        let beyond = if upper { p + v > at } else { p + v < at };
        if beyond && v != 0.0 {
            let t = ((at - p) / v).clamp(0.0, 1.0);
            if best.is_none_or(|(bt, _)| t < bt) {
                best = Some((t, k));
            }
        }
    }
    match best {
        None => Crossing::Inside,
        Some((t, k)) => {
            let at = from + d * t;
            if body.free[k] { Crossing::Free(at) } else { Crossing::Held(at) }
        }
    }
}
