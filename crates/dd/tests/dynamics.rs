//! Dislocation interactions and motion: the repulsion of like dislocations on one plane, drag,
//! annihilation, exits, obstacles and sources (their dipoles kept out of where they may not be
//! born), with the total Burgers vector conserved.

use nanoindent_core::units::EV_PER_A3_TO_GPA;
use nanoindent_core::{Sym2, Vec2};
use nanoindent_dd::dynamics::{Body, Happening, Mobility};
use nanoindent_dd::{Dislocations, Isotropic, Obstacle, Source, State};

const R0: f64 = 2.44793;
const T: f64 = 2.0871; // layer thickness, Å

fn set() -> Dislocations {
    Dislocations::new(Isotropic::from_stiffness(5.17680, 2.78109, 1.19786, R0), R0)
}

fn mobility() -> Mobility {
    Mobility { drag_pa_s: 1.5e-4, thickness_a: T, speed_cap_a_per_ps: 15.0 }
}

fn body() -> Body {
    Body { lo: Vec2::new(-1000.0, -1000.0), hi: Vec2::new(1000.0, 1000.0), free: [true; 4], no_birth: None }
}

/// The same hat stress at every point where `step` needs one.
fn uniform(d: &Dislocations, hat: Sym2) -> Vec<Sym2> {
    let mut q = Vec::new();
    d.query_points(&mut q);
    vec![hat; q.len()]
}

/// A hat stress that is a pure resolved shear τ (eV/Å²) on slip system `slip`.
fn shear_on(d: &Dislocations, slip: usize, tau: f64) -> Sym2 {
    let sys = d.systems[slip];
    Sym2::sym_outer(sys.s, sys.m) * (2.0 * tau)
}

#[test]
fn like_dislocations_on_one_plane_repel_with_b_d_over_x() {
    for slip in 0..3 {
        let mut d = set();
        let s = d.systems[slip].s;
        let x = 40.0;
        d.add(Vec2::new(5.0, 7.0), slip, 1.0, 1.0, 1e9);
        d.add(Vec2::new(5.0, 7.0) + s * x, slip, 1.0, 1.0, 1e9);
        d.step(0.0, 0.01, &uniform(&d, Sym2::ZERO), &mobility(), &body());
        let expect = R0 * d.medium.d(R0) / x;
        assert!((d.list[1].glide_force - expect).abs() < 1e-12 * expect, "slip {slip}: {}", d.list[1].glide_force);
        assert!((d.list[0].glide_force + expect).abs() < 1e-12 * expect);
        // held: they did not move
        assert_eq!(d.list[0].x, Vec2::new(5.0, 7.0));
    }
}

#[test]
fn drag_gives_the_glide_speed() {
    // τ = 1 GPa, b = 2.448 Å, B = 1.5e-4 Pa·s: v = bτ/B = 1632 m/s
    let m = Mobility { speed_cap_a_per_ps: 1e9, ..mobility() };
    let tau_2d = 1.0 / EV_PER_A3_TO_GPA * T;
    let v = m.velocity(R0 * tau_2d) * 100.0;
    assert!((v - R0 * 1e-10 * 1e9 / 1.5e-4).abs() < 1e-6 * v, "{v} m/s");
    assert_eq!(mobility().velocity(R0 * tau_2d), 15.0, "capped");
}

#[test]
fn opposite_dislocations_on_one_plane_attract_and_annihilate() {
    let mut d = set();
    let s = d.systems[1].s;
    d.add(Vec2::ZERO, 1, 1.0, 1.0, 0.0);
    d.add(s * 60.0, 1, -1.0, 1.0, 0.0);
    assert_eq!(d.total_burgers(), Vec2::ZERO);
    let mut annihilated = 0;
    for k in 0..20000 {
        let e = d.step(k as f64 * 0.01, 0.01, &uniform(&d, Sym2::ZERO), &mobility(), &body());
        annihilated += e.annihilations;
        if d.list.is_empty() {
            break;
        }
    }
    assert_eq!(annihilated, 1);
    assert!(d.list.is_empty());
    // the log's record: both ids, between where they started
    match d.happened[..] {
        [Happening::Annihilated { ids: (0, 1), at }] => {
            assert!(at.perp_dot(s).abs() < 1e-9 && at.dot(s) > 0.0 && at.dot(s) < 60.0, "{at}")
        }
        ref other => panic!("{other:?}"),
    }
    // on neighbouring planes they would not
    let mut d = set();
    d.add(Vec2::ZERO, 1, 1.0, 1.0, 0.0);
    d.add(s * 3.0 + d.systems[1].m * (2.0 * d.plane_spacing_a), 1, -1.0, 1.0, 1e9);
    d.step(0.0, 0.01, &uniform(&d, Sym2::ZERO), &mobility(), &body());
    assert_eq!(d.list.len(), 2);
}

#[test]
fn a_dislocation_pushed_to_a_free_surface_exits_and_keeps_the_burgers_vector() {
    let mut d = set();
    let b = Body {
        lo: Vec2::new(0.0, 0.0),
        hi: Vec2::new(500.0, 200.0),
        free: [false, false, false, true],
        no_birth: None,
    };
    d.add(Vec2::new(250.0, 150.0), 1, 1.0, -1.0, 0.0);
    let before = d.total_burgers();
    let hat = shear_on(&d, 1, 0.02);
    let mut exits = 0;
    for k in 0..2000 {
        exits += d.step(k as f64 * 0.01, 0.01, &uniform(&d, hat), &mobility(), &b).exits;
    }
    assert_eq!(exits, 1);
    assert_eq!(d.list[0].state, State::Exited);
    match d.happened[..] {
        [Happening::Exited { id: 0, at }] => assert!((at.y - 200.0).abs() < 1e-9, "{at}"),
        ref other => panic!("{other:?}"),
    }
    assert!(d.list[0].x.y > 200.0 && d.list[0].x.y < 200.0 + R0, "{}", d.list[0].x);
    // it left along its 60° plane
    let moved = d.list[0].x - Vec2::new(250.0, 150.0);
    assert!(moved.perp_dot(d.systems[1].s).abs() < 1e-9);
    assert!((d.total_burgers() - before).length() < 1e-12);
    // pushed the other way it stops a Burgers vector above the held bottom
    let mut d = set();
    d.add(Vec2::new(250.0, 10.0), 1, 1.0, 1.0, 0.0);
    for k in 0..500 {
        d.step(k as f64 * 0.01, 0.01, &uniform(&d, hat * -1.0), &mobility(), &b);
    }
    assert_eq!(d.list[0].state, State::Dd);
    assert!((d.list[0].x.y - R0).abs() < 1e-9, "{}", d.list[0].x);
}

#[test]
fn obstacles_hold_weak_stresses_and_yield_to_strong_ones() {
    let run = |tau: f64| {
        let mut d = set();
        let s = d.systems[2].s;
        d.obstacles.push(Obstacle { x: s * 30.0, strength: 0.01 });
        d.add(Vec2::ZERO, 2, 1.0, 1.0, 0.0);
        let hat = shear_on(&d, 2, tau);
        for k in 0..1500 {
            d.step(k as f64 * 0.01, 0.01, &uniform(&d, hat), &mobility(), &body());
        }
        d.list[0].x.dot(s)
    };
    assert!((run(0.005) - 30.0).abs() < 1e-9, "held at the obstacle");
    assert!(run(0.02) > 30.0, "passed");
}

#[test]
fn a_source_emits_a_dipole_after_its_nucleation_time() {
    let mut d = set();
    let strength = 0.01;
    d.sources.push(Source { x: Vec2::new(10.0, 20.0), slip: 1, strength, nucleation_ps: 1.0, timer_ps: 0.0 });
    let hat = shear_on(&d, 1, 0.012);
    let mut nucleated = Vec::new();
    for k in 0..150 {
        let e = d.step(k as f64 * 0.01, 0.01, &uniform(&d, hat), &mobility(), &body());
        if e.nucleations > 0 {
            nucleated.push(k);
        }
        if k == 100 {
            assert_eq!(d.list.len(), 2);
        }
    }
    // 1 ps at 0.01 ps per step: the 100th step (index 99) nucleates
    assert_eq!(nucleated[0], 99);
    assert_eq!(d.total_burgers(), Vec2::ZERO);
    // born at the spacing where their attraction equals the strength, then driven apart
    let mut fresh = set();
    fresh.sources.push(Source { x: Vec2::ZERO, slip: 1, strength, nucleation_ps: 0.0, timer_ps: 0.0 });
    fresh.step(0.0, 0.01, &uniform(&fresh, hat), &mobility(), &body());
    let l = (fresh.list[0].x - fresh.list[1].x).length();
    assert!((l - fresh.medium.d(R0) / strength).abs() < 1e-9, "{l}");
    // the positive one ahead along s under a positive shear
    assert!(fresh.list[0].sign == 1.0 && fresh.list[0].x.dot(fresh.systems[1].s) > 0.0);
    // below the strength: nothing
    let mut weak = set();
    weak.sources.push(Source { x: Vec2::ZERO, slip: 1, strength, nucleation_ps: 0.0, timer_ps: 0.0 });
    let hat = uniform(&weak, shear_on(&weak, 1, 0.009));
    weak.step(0.0, 0.01, &hat, &mobility(), &body());
    assert!(weak.list.is_empty());
}

#[test]
fn a_dipole_member_born_beyond_a_free_surface_exits_there_at_once() {
    // spacing D/τ ≈ 470 Å from a source 50 Å below the free top: the member sent up along 60°
    // crosses the top at once; the other stays inside
    let b = Body {
        lo: Vec2::new(0.0, 0.0),
        hi: Vec2::new(2000.0, 1000.0),
        free: [false, false, false, true],
        no_birth: None,
    };
    let mut d = set();
    let strength = 0.002;
    let x = Vec2::new(1000.0, 950.0);
    d.sources.push(Source { x, slip: 1, strength, nucleation_ps: 0.0, timer_ps: 0.0 });
    let e = d.step(0.0, 0.01, &uniform(&d, shear_on(&d, 1, 0.003)), &mobility(), &b);
    let half = 0.5 * d.medium.d(R0) / strength;
    assert!(half > 100.0, "{half}");
    assert_eq!((e.nucleations, e.exits), (1, 1));
    let s = d.systems[1].s;
    assert_eq!(d.list[0].state, State::Exited);
    match d.happened[..] {
        [Happening::Exited { id, at }] => {
            assert_eq!(id, d.list[0].id);
            assert!((at.y - 1000.0).abs() < 1e-9 && (at - x).perp_dot(s).abs() < 1e-9, "{at}");
            // one Burgers vector beyond the crossing, on its plane
            assert!(((d.list[0].x - at) - s * R0).length() < 1e-9, "{}", d.list[0].x);
        }
        ref other => panic!("{other:?}"),
    }
    // the other member inside, at the full half-spacing from the source
    assert_eq!(d.list[1].state, State::Dd);
    assert!((d.list[1].x - (x - s * half)).length() < 1e-9);
    assert_eq!(d.total_burgers(), Vec2::ZERO);
}

#[test]
fn a_dipole_member_stops_at_the_border_of_the_no_birth_rectangle() {
    let x = Vec2::new(0.0, 0.0);
    let (lo, hi) = (Vec2::new(40.0, -500.0), Vec2::new(400.0, 500.0));
    let body = Body { no_birth: Some([lo, hi]), ..body() };
    let mut d = set();
    let strength = 0.002;
    d.sources.push(Source { x, slip: 0, strength, nucleation_ps: 0.0, timer_ps: 0.0 });
    let e = d.step(0.0, 0.01, &uniform(&d, shear_on(&d, 0, 0.003)), &mobility(), &body);
    let half = 0.5 * d.medium.d(R0) / strength;
    assert!(half > lo.x, "{half}");
    assert_eq!((e.nucleations, e.exits), (1, 0));
    // along 0°: the member sent towards +x stops at x = 40 Å, the other goes its full way
    assert!((d.list[0].x - Vec2::new(40.0, 0.0)).length() < 1e-9, "{}", d.list[0].x);
    assert!((d.list[1].x - Vec2::new(-half, 0.0)).length() < 1e-9, "{}", d.list[1].x);
    assert!(d.list.iter().all(|m| m.state == State::Dd));
    // a way that misses the rectangle is not shortened
    let mut d = set();
    d.sources.push(Source { x: Vec2::new(0.0, 600.0), slip: 0, strength, nucleation_ps: 0.0, timer_ps: 0.0 });
    d.step(0.0, 0.01, &uniform(&d, shear_on(&d, 0, 0.003)), &mobility(), &body);
    assert!((d.list[0].x - Vec2::new(half, 600.0)).length() < 1e-9, "{}", d.list[0].x);
}
