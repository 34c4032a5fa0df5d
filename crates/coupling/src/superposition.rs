//! The van der Giessen–Needleman superposition between the dislocations and the continuum
//! (MSMSE 3:689, 1995): the fields are u = ũ + û and σ = σ̃ + σ̂, with ũ, σ̃ the summed
//! infinite-medium fields of the dislocations and û, σ̂ the smooth correction that the GIMP solver
//! carries. Before each GIMP step the correction gets its boundary data:
//! * on the free surfaces the traction T̂ = −σ̃·n: each surface point receives the external force
//!   −σ̃(x_s)·n · 2 l_p, with x_s the middle of its surface segment;
//! * on the fixed boundary û = −ũ: each fixed node that carries material is driven towards −ũ at
//!   its position (a first-order lag of `relax_ps`, so that a dislocation that appears does not
//!   jolt the boundary; the targets are refreshed every `boundary_every` steps, as ũ changes
//!   slowly that far from the dislocations);
//! * under the indenter the contact holds the total surface velocity v̂ + dũ/dt out of it, with
//!   dũ/dt the rate at which the contact nodes follow ũ (the same lag `relax_ps`, so that a
//!   nucleated dipole moves the surface over that time rather than in one step; ũ there is
//!   refreshed every `boundary_every` steps, well within the lag).
//!
//! After the step σ̂ is interpolated from the grid at the cores and sources (`hat_stress`). The
//! material points' stresses are σ̂ alone: σ̃ never enters the internal forces.

use nanoindent_core::{Sym2, Vec2};
use nanoindent_dd::dynamics::State;
use nanoindent_dd::{Dislocations, FieldSum};
use nanoindent_gimp::Solver;
use nanoindent_gimp::points::{SURFACE_BOTTOM, SURFACE_LEFT, SURFACE_RIGHT, SURFACE_TOP};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Boundary data of the correction problem, kept from step to step.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Superposition {
    /// Which point edges are free surfaces (bits of `nanoindent_gimp::points`).
    pub free_edges: u8,
    /// Time constant with which the fixed nodes follow −ũ, ps.
    pub relax_ps: f64,
    /// Fixed free-kind nodes and the displacement applied to each so far (Å).
    fixed: Vec<(u32, Vec2)>,
    /// Per contact node: ũ there (refreshed with the fixed-boundary targets) and the part of it
    /// already passed to the contact.
    contact_u: BTreeMap<u32, (Vec2, Vec2)>,
    scratch_nodes: Vec<usize>,
    forces: Vec<(u32, Vec2)>,
    sum: FieldSum,
    /// −ũ at the fixed nodes, refreshed every `boundary_every` steps (as ũ at the contact nodes).
    targets: Vec<Vec2>,
    /// Steps between refreshes of the fixed-boundary targets (ũ there changes slowly).
    pub boundary_every: usize,
    steps: usize,
}

impl Superposition {
    /// Boundary data for `solver`, whose points' `surface` flags mark the edges of the
    /// workpiece; `free_edges` says which of those edges are free surfaces.
    pub fn new(solver: &Solver, free_edges: u8) -> Self {
        let g = &solver.grid;
        let fixed = (0..g.node_count())
            .filter(|&n| g.fixed[n] && g.kind[n] == nanoindent_gimp::NodeKind::Free)
            .map(|n| (n as u32, Vec2::ZERO))
            .collect();
        Superposition {
            free_edges,
            relax_ps: 0.5,
            fixed,
            contact_u: BTreeMap::new(),
            scratch_nodes: Vec::new(),
            forces: Vec::new(),
            sum: FieldSum::default(),
            targets: Vec::new(),
            boundary_every: 10,
            steps: 0,
        }
    }

    /// Sets the boundary data for the coming GIMP step of `dt` ps: surface forces on the points,
    /// prescribed velocities of the fixed nodes, and (when `contact_zone` gives the rectangle in
    /// which nodes may touch the indenter) the contact velocity offsets.
    pub fn apply(&mut self, solver: &mut Solver, dd: &Dislocations, dt: f64, contact_zone: Option<(Vec2, Vec2)>) {
        let has_field = dd.list.iter().any(|d| d.state != State::Md);
        dd.field_sum(&mut self.sum);
        let sum = &self.sum;
        // free-surface tractions
        let pts = &solver.points;
        let free = self.free_edges;
        self.forces.clear();
        self.forces.extend((0..pts.len()).filter(|&p| pts.surface[p] & free != 0).map(|p| (p as u32, Vec2::ZERO)));
        if has_field {
            self.forces.par_iter_mut().with_min_len(64).for_each(|(p, f)| {
                let p = *p as usize;
                let (x, l, edges) = (pts.x[p], pts.half_width[p], pts.surface[p] & free);
                for (bit, n) in [
                    (SURFACE_LEFT, Vec2::NEG_X),
                    (SURFACE_RIGHT, Vec2::X),
                    (SURFACE_BOTTOM, Vec2::NEG_Y),
                    (SURFACE_TOP, Vec2::Y),
                ] {
                    if edges & bit != 0 {
                        let sigma = sum.stress(x + n * l);
                        *f -= sigma.dot(n) * (2.0 * l);
                    }
                }
            });
        }
        let pts = &mut solver.points;
        pts.external_force.iter_mut().for_each(|f| *f = Vec2::ZERO);
        for &(p, f) in &self.forces {
            pts.external_force[p as usize] = f;
        }
        // fixed boundary: û → −ũ
        let g = &mut solver.grid;
        let rate = 1.0 / self.relax_ps.max(dt);
        let refresh = self.steps.is_multiple_of(self.boundary_every.max(1));
        if refresh || self.targets.len() != self.fixed.len() {
            // only the nodes that carry material matter
            self.targets = self
                .fixed
                .par_iter()
                .map(|&(n, _)| {
                    let n = n as usize;
                    if has_field && g.mass[n] > 0.0 { -dd.tilde_displacement(g.node_position(n)) } else { Vec2::ZERO }
                })
                .collect();
        }
        self.steps += 1;
        for ((n, applied), &target) in self.fixed.iter_mut().zip(&self.targets) {
            let v = (target - *applied) * rate;
            g.fixed_velocity[*n as usize] = v;
            *applied += v * dt;
        }
        // the dislocations' own surface velocity under the indenter
        solver.contact_velocity_offset.clear();
        let Some((lo, hi)) = contact_zone else {
            self.contact_u.clear();
            return;
        };
        if !has_field {
            return;
        }
        g.free_nodes_in(lo, hi, &mut self.scratch_nodes);
        // ũ at the zone's nodes: for nodes new to the zone, and for all on a refresh step
        let known = &self.contact_u;
        let now: Vec<(u32, Option<Vec2>)> = self
            .scratch_nodes
            .par_iter()
            .map(|&n| {
                let fresh = refresh || !known.contains_key(&(n as u32));
                (n as u32, fresh.then(|| dd.tilde_displacement(g.node_position(n))))
            })
            .collect();
        // each contact node's share of ũ follows ũ with the lag `relax_ps`; a node new to the
        // zone starts with all of it
        let mut followed = BTreeMap::new();
        for &(n, u) in &now {
            let (target, applied) = match (u, known.get(&n)) {
                (Some(u), Some(&(_, applied))) => (u, applied),
                (Some(u), None) => (u, u),
                (None, Some(&(target, applied))) => (target, applied),
                (None, None) => unreachable!("a node new to the zone is always evaluated"),
            };
            let v = (target - applied) * rate;
            solver.contact_velocity_offset.push((n, v));
            followed.insert(n, (target, applied + v * dt));
        }
        self.contact_u = followed;
    }

    /// The fixed nodes it drives where they carry material, as one flag per node of `solver`'s
    /// grid (for a shared continuum, whose processes must all know their masses:
    /// `Solver::hand_over_nodes`).
    pub fn fixed_node_flags(&self, solver: &Solver) -> Vec<bool> {
        let mut flags = vec![false; solver.grid.node_count()];
        for &(n, _) in &self.fixed {
            flags[n as usize] = true;
        }
        flags
    }

    /// Records that the correction field at the fixed nodes that carry material has been moved
    /// by `by(x)` (Å, at the node's position x) without the nodes' help, as when the material
    /// points take over or give up a dislocation's field at once: the nodes then drive û
    /// towards −ũ from there. The targets −ũ are refreshed at the next `apply` (the
    /// dislocations have changed).
    pub fn shift_fixed(&mut self, solver: &Solver, by: impl Fn(Vec2) -> Vec2) {
        let g = &solver.grid;
        for (n, applied) in self.fixed.iter_mut() {
            if g.mass[*n as usize] > 0.0 {
                *applied += by(g.node_position(*n as usize));
            }
        }
        self.targets.clear();
    }

    /// The hat stress at the points where the dislocations need it (`Dislocations::query_points`),
    /// from the grid of the last step ([`Solver::stresses_at`]: with a shared continuum, from
    /// the nodes' owners, on every process at once).
    pub fn hat_stress(&self, solver: &mut Solver, dd: &Dislocations, query: &mut Vec<Vec2>, out: &mut Vec<Sym2>) {
        dd.query_points(query);
        solver.stresses_at(query, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nanoindent_gimp::{Grid, LinearElastic, Points};

    /// A 40 Å × 40 Å block on cells of 4 Å with a fixed bottom, one step old (its nodes carry
    /// mass), and an edge dislocation 20 Å above the bottom.
    fn block() -> (Solver, Dislocations) {
        let material = LinearElastic { c11: 5.2, c12: 2.8, c66: 1.2, density: 12.0 };
        let mut grid = Grid::new(Vec2::new(-8.0, -8.0), 4.0, 15, 15, [false; 2]);
        grid.fix_where(|x| x.y <= 1e-9);
        let points = Points::fill_rectangle(Vec2::ZERO, Vec2::splat(40.0), 4.0, 2, material.density);
        let mut solver = Solver::new(grid, points, material);
        solver.step(1e-3);
        let iso = nanoindent_dd::Isotropic::from_stiffness(material.c11, material.c12, material.c66, 2.5);
        let mut dd = Dislocations::new(iso, 2.5);
        dd.add(Vec2::new(20.0, 20.0), 1, 1.0, 1.0, 0.0);
        (solver, dd)
    }

    #[test]
    fn fixed_nodes_already_shifted_by_minus_tilde_u_are_not_driven() {
        let (mut solver, dd) = block();
        let dt = 0.01;
        // unshifted: the fixed nodes with material move towards −ũ
        let mut sup = Superposition::new(&solver, SURFACE_TOP);
        sup.apply(&mut solver, &dd, dt, None);
        let g = &solver.grid;
        let driven: Vec<usize> = (0..g.node_count()).filter(|&n| g.fixed[n] && g.mass[n] > 0.0).collect();
        assert!(driven.len() > 10);
        let fastest = driven.iter().map(|&n| g.fixed_velocity[n].length()).fold(0.0, f64::max);
        assert!(fastest > 0.01, "{fastest} Å/ps");
        for &n in &driven {
            let expected = -dd.tilde_displacement(g.node_position(n)) / sup.relax_ps;
            assert!((g.fixed_velocity[n] - expected).length() < 1e-12);
        }
        // told that û there is −ũ already, they stay put, also when the dislocation appeared
        // after the targets were last taken (between refreshes)
        let none = Dislocations::new(dd.medium, 2.5);
        let mut sup = Superposition::new(&solver, SURFACE_TOP);
        sup.apply(&mut solver, &none, dt, None);
        sup.shift_fixed(&solver, |x| -dd.tilde_displacement(x));
        sup.apply(&mut solver, &dd, dt, None);
        let g = &solver.grid;
        let fastest = driven.iter().map(|&n| g.fixed_velocity[n].length()).fold(0.0, f64::max);
        assert!(fastest < 1e-12, "{fastest} Å/ps");
    }
}
