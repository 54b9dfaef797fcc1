//! The lean 6-D pass and the exact planar pass against the oracle (the straightforward pass they
//! replaced, `oracle.rs`) on random rods, and the planarity rule.

use super::oracle;
use super::*;
use crate::preset::Preset;
use crate::tendon::TendonPath;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Largest |x| of a slice, at least the smallest positive normal (so an all-zero quantity compares exactly).
fn scale(x: &[f64]) -> f64 {
    x.iter().fold(f64::MIN_POSITIVE, |m, v| m.max(v.abs()))
}

/// `got` equals `want` to `rel` of the largest entry of `want`.
fn assert_close(got: &[f64], want: &[f64], rel: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    let tol = rel * scale(want);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= tol, "{what}[{i}]: {g:e} vs {w:e} (tol {tol:e})");
    }
}

/// The used blocks of two term sets agree to `rel`, quantity by quantity.
fn assert_terms_close(rod: &Rod, got: &RodTerms, want: &RodTerms, rel: f64) {
    let (n, nt) = (rod.dof(), rod.n_tendons());
    let block = |m: &DofMat| -> Vec<f64> { (0..n).flat_map(|a| (0..n).map(move |c| m[(a, c)])).collect() };
    assert_close(&block(&got.mass), &block(&want.mass), rel, "M");
    assert_close(
        &got.gravity.as_slice()[..n],
        &want.gravity.as_slice()[..n],
        rel,
        "F_g",
    );
    assert_close(
        &got.coriolis.as_slice()[..n],
        &want.coriolis.as_slice()[..n],
        rel,
        "F_c",
    );
    let b = |m: &TendonMat| -> Vec<f64> { (0..n).flat_map(|a| (0..nt).map(move |i| m[(a, i)])).collect() };
    assert_close(&b(&got.tendon_matrix), &b(&want.tendon_matrix), rel, "B");
    assert_close(&got.tendon_lengths[..nt], &want.tendon_lengths[..nt], rel, "l");
    // The padding stays zero.
    assert!(got
        .mass
        .iter()
        .enumerate()
        .all(|(i, v)| (i % MAX_DOF < n && i / MAX_DOF < n) || *v == 0.0));
}

/// A random rod: a random basis (every strain row on or off, orders 0..3; `planar` keeps rows 1, 3, 5),
/// random tendons (3D unless `planar`), base rotation, quadrature and Magnus order.
fn random_rod(seed: u64, planar: bool) -> Rod {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut p = Preset::thesis();
    let order = |rng: &mut ChaCha8Rng, on: f64| -> Option<u32> {
        rng.random_bool(on).then(|| rng.random_range(0..4))
    };
    loop {
        let b = &mut p.rod.basis;
        b.family = if rng.random_bool(0.5) {
            BasisFamily::Monomial
        } else {
            BasisFamily::Legendre
        };
        b.bending_y = order(&mut rng, 0.9);
        b.elongation = order(&mut rng, 0.6);
        b.shear_z = order(&mut rng, 0.3);
        if planar {
            b.torsion = None;
            b.bending_z = None;
            b.shear_y = None;
        } else {
            b.torsion = order(&mut rng, 0.5);
            b.bending_z = order(&mut rng, 0.6);
            b.shear_y = order(&mut rng, 0.3);
        }
        let n = p.rod.basis.dofs().len();
        if (1..=MAX_DOF).contains(&n) {
            break;
        }
    }
    p.rod.magnus_order = if rng.random_bool(0.7) { 4 } else { 2 };
    p.rod.quadrature_points = rng.random_range(3..14);
    let ry = rng.random_range(-1.5..1.5);
    p.rod.base.rotation_vector_rad = if planar {
        [0.0, ry, 0.0]
    } else {
        [rng.random_range(-0.5..0.5), ry, rng.random_range(-0.5..0.5)]
    };
    p.rod.base.position_m = [
        rng.random_range(-0.1..0.1),
        rng.random_range(-0.1..0.1),
        rng.random_range(-0.1..0.1),
    ];
    let nt = rng.random_range(0..=MAX_TENDONS); // up to two groups of the planar tendon loop
    let side = |rng: &mut ChaCha8Rng| {
        if planar {
            0.0
        } else {
            rng.random_range(-0.01..0.01)
        }
    };
    let tendons = (0..nt)
        .map(|i| {
            let path = match i % 3 {
                0 => TendonPath::Linear {
                    y_base_m: side(&mut rng),
                    z_base_m: rng.random_range(-0.015..0.015),
                    y_tip_m: side(&mut rng),
                    z_tip_m: rng.random_range(-0.005..0.005),
                },
                1 => TendonPath::Sinusoid {
                    amplitude_y_m: side(&mut rng),
                    amplitude_z_m: rng.random_range(-0.005..0.005),
                    half_waves: rng.random_range(0.5..2.0),
                    phase_rad: rng.random_range(0.0..3.0),
                    offset_y_m: side(&mut rng),
                    offset_z_m: rng.random_range(-0.005..0.005),
                },
                _ => TendonPath::PiecewiseLinear {
                    s: vec![0.0, 0.4, 1.0],
                    y_m: if planar {
                        vec![]
                    } else {
                        vec![side(&mut rng), side(&mut rng), side(&mut rng)]
                    },
                    z_m: vec![rng.random_range(-0.01..0.01), rng.random_range(-0.01..0.01), 0.0],
                },
            };
            crate::tendon::Tendon {
                name: format!("t{i}"),
                path,
            }
        })
        .collect();
    Rod::new(p.rod, tendons).unwrap()
}

/// A random planar rod and the same rod with other random (planar) tendons.
fn rods_sharing_kinematics(seed: u64) -> (Rod, Rod) {
    let a = random_rod(seed, true);
    let other = random_rod(seed ^ 0xa5a5, true);
    let b = Rod::new(a.params().clone(), other.tendons().to_vec()).unwrap();
    (a, b)
}

/// A random state of `rod` (bending up to about 2 rad over the rod) and a gravity vector (in x–z if `planar`).
fn random_state(rod: &Rod, seed: u64, planar: bool) -> (Vec<f64>, Vec<f64>, Vec3) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let n = rod.dof();
    let q = (0..n).map(|_| rng.random_range(-1.5..1.5)).collect();
    let qd = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
    let gy = if planar { 0.0 } else { rng.random_range(-5.0..5.0) };
    (
        q,
        qd,
        Vec3::new(rng.random_range(-5.0..5.0), gy, rng.random_range(-10.0..0.0)),
    )
}

fn evaluated(rod: &Rod, q: &[f64], qd: &[f64], g: &Vec3, six_d: bool) -> RodTerms {
    let mut t = RodTerms::default();
    if six_d {
        rod.evaluate_6d(q, qd, g, &mut t);
    } else {
        rod.evaluate(q, qd, g, &mut t);
    }
    t
}

/// Every stored term as its bit pattern (for comparisons that must be exact).
fn term_bits(t: &RodTerms) -> Vec<u64> {
    let all = t
        .mass
        .iter()
        .chain(&t.gravity)
        .chain(&t.coriolis)
        .chain(&t.tendon_matrix);
    all.chain(&t.tendon_lengths).map(|v| v.to_bits()).collect()
}

/// One pass's term signature: (rod, q, q̇, gravity, out).
type Pass = fn(&Rod, &[f64], &[f64], &Vec3, &mut RodTerms);

/// `dispatched` (the build the CPU runs) and `baseline` give the same bits on a random rod (`planar` or 3-D).
fn same_bits_on_every_instruction_set(
    seed: u64,
    planar: bool,
    dispatched: Pass,
    baseline: Pass,
) -> Result<(), TestCaseError> {
    let rod = random_rod(seed, planar);
    let (q, qd, g) = random_state(&rod, seed, planar);
    let (mut got, mut want) = (RodTerms::default(), RodTerms::default());
    dispatched(&rod, &q, &qd, &g, &mut got);
    baseline(&rod, &q, &qd, &g, &mut want);
    prop_assert_eq!(term_bits(&got), term_bits(&want));
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    // The lean 6-D pass (n-sized columns, T formed once per interval) gives the oracle's terms to 1e-12 of
    // each quantity's size, on random 3D rods with 1 to 16 coordinates (sized and general paths).
    #[test]
    fn lean_6d_pass_matches_oracle(seed in any::<u64>()) {
        let rod = random_rod(seed, false);
        let (q, qd, g) = random_state(&rod, seed, false);
        let want = oracle::evaluate(&rod, &q, &qd, &g);
        assert_terms_close(&rod, &evaluated(&rod, &q, &qd, &g, true), &want, 1e-12);
        // Node by node: pose, Jacobian columns, twist, ψ.
        let nodes = oracle::nodes(&rod, &q, &qd);
        for (k, got) in rod.node_states(&q, &qd).iter().enumerate() {
            let o = &nodes[k];
            assert_close(got.pose.rot.as_slice(), o.pose.rot.as_slice(), 1e-12, "R");
            assert_close(got.pose.pos.as_slice(), o.pose.pos.as_slice(), 1e-12, "r");
            let jac: Vec<f64> = o.jac[..rod.dof()].iter().flat_map(|c| c.iter().copied()).collect();
            assert_close(got.jacobian.as_slice(), &jac, 1e-12, "J");
            assert_close(got.twist.as_slice(), o.twist.as_slice(), 1e-12, "eta");
            assert_close(got.jdot_qd.as_slice(), o.jdot_qd.as_slice(), 1e-12, "psi");
        }
    }

    // The planar pass (taken automatically) equals the 6-D pass and the oracle to 1e-12 on random planar rods.
    #[test]
    fn planar_pass_matches_6d_pass(seed in any::<u64>()) {
        let rod = random_rod(seed, true);
        let (q, qd, g) = random_state(&rod, seed, true);
        prop_assert!(rod.is_planar(&g));
        let planar = evaluated(&rod, &q, &qd, &g, false);
        assert_terms_close(&rod, &planar, &evaluated(&rod, &q, &qd, &g, true), 1e-12);
        assert_terms_close(&rod, &planar, &oracle::evaluate(&rod, &q, &qd, &g), 1e-12);
    }

    // The pass the CPU runs (AVX2 where it has it, chosen at run time) gives the baseline build's terms bit
    // for bit: the wider instructions carry the same operations in the same order (on a CPU without AVX2 both
    // sides are the baseline build).
    #[test]
    fn planar_pass_is_the_same_on_every_instruction_set(seed in any::<u64>()) {
        same_bits_on_every_instruction_set(seed, true, planar::planar_terms, planar::planar_terms_baseline)?;
    }

    // Two rods with the same kinematics and different tendons (counts included), evaluated as a pair under
    // different gravity, give each the terms of its own evaluation bit for bit, on both instruction sets.
    #[test]
    fn planar_pair_is_two_evaluations(seed in any::<u64>()) {
        let (a, b) = rods_sharing_kinematics(seed);
        prop_assert!(a.shares_planar_kinematics(&b) && b.shares_planar_kinematics(&a));
        let (qa, qda, ga) = random_state(&a, seed, true);
        let (qb, qdb, gb) = random_state(&b, seed.wrapping_add(1), true);
        let ga = if seed % 3 == 0 { Vec3::zeros() } else { ga };
        let (mut pa, mut pb) = (RodTerms::default(), RodTerms::default());
        Rod::evaluate_planar_pair([&a, &b], [&qa, &qb], [&qda, &qdb], [&ga, &gb], [&mut pa, &mut pb]);
        for (rod, q, qd, g, pair) in [(&a, &qa, &qda, &ga, &pa), (&b, &qb, &qdb, &gb, &pb)] {
            let (mut single, mut baseline) = (RodTerms::default(), RodTerms::default());
            rod.evaluate(q, qd, g, &mut single);
            planar::planar_terms_baseline(rod, q, qd, g, &mut baseline);
            prop_assert_eq!(term_bits(pair), term_bits(&single));
            prop_assert_eq!(term_bits(pair), term_bits(&baseline));
        }
    }

    // The same for the 6-D pass, on random 3-D rods.
    #[test]
    fn six_d_pass_is_the_same_on_every_instruction_set(seed in any::<u64>()) {
        same_bits_on_every_instruction_set(seed, false, terms::six_d_terms, terms::six_d_terms_baseline)?;
    }

    // Two rods that share their kinematics (another density, tendons and gravity) evaluated from one 6-D
    // recursion give the bits of two 6-D evaluations, on random 3-D rods (sized and general paths).
    #[test]
    fn shared_6d_pass_is_two_evaluations(seed in any::<u64>()) {
        let rod = random_rod(seed, false);
        let (q, qd, g) = random_state(&rod, seed, false);
        let mut params = rod.params().clone();
        params.material.density_kg_m3 *= 1.3;
        let mut tendons = rod.tendons().to_vec();
        tendons.reverse();
        tendons.truncate(tendons.len().saturating_sub(1));
        let other = Rod::new(params, tendons).unwrap();
        prop_assert!(rod.shares_kinematics(&other));
        prop_assert!(!rod.shares_planar_kinematics(&other), "the inertia differs");
        let g2 = Vec3::new(g.z, -g.x, g.y);
        let (mut got, mut got2) = (RodTerms::default(), RodTerms::default());
        Rod::evaluate_6d_sharing([&rod, &other], &q, &qd, [&g, &g2], [&mut got, &mut got2]);
        prop_assert_eq!(term_bits(&got), term_bits(&evaluated(&rod, &q, &qd, &g, true)));
        prop_assert_eq!(term_bits(&got2), term_bits(&evaluated(&other, &q, &qd, &g2, true)));
    }

    // The planar pose-only pass (taken automatically) equals the 6-D one to 1e-12 (positions relative to the
    // rod's length scale, rotations absolute) on random planar rods.
    #[test]
    fn planar_pose_pass_matches_6d_pose_pass(seed in any::<u64>()) {
        let rod = random_rod(seed, true);
        let (q, _, _) = random_state(&rod, seed, true);
        let grid = rod.kinematic_grid(&[0.0, 0.13, 0.5, 0.77, 1.0]).unwrap();
        let (mut planar, mut full) = (Vec::new(), Vec::new());
        rod.pose_pass(&grid.grid, &q, |_, p| planar.push(*p));
        rod.pose_pass_6d(&grid.grid, &q, |_, p| full.push(*p));
        prop_assert_eq!(planar.len(), full.len());
        let scale = full.iter().map(|p| p.pos.norm()).fold(1e-3, f64::max);
        for (a, b) in planar.iter().zip(&full) {
            prop_assert!((a.pos - b.pos).norm() <= 1e-12 * scale, "{:?} vs {:?}", a.pos, b.pos);
            prop_assert!((a.rot - b.rot).abs().max() <= 1e-12, "{} vs {}", a.rot, b.rot);
        }
    }

    // Poses from the pose-only pass equal the full pass's, point by point, on random 3D rods.
    #[test]
    fn pose_only_pass_matches_full_pass(seed in any::<u64>()) {
        let rod = random_rod(seed, false);
        let (q, _, _) = random_state(&rod, seed, false);
        let s = [0.0, 0.13, 0.5, 0.77, 1.0];
        let grid = rod.kinematic_grid(&s).unwrap();
        let mut poses = [Pose::identity(); 5];
        rod.poses(&grid, &q, &mut poses);
        let zeros = vec![0.0; rod.dof()];
        let mut full = Vec::new();
        rod.pass(&grid.grid, &q, &zeros, |p| full.push((grid.grid.x[p.index], *p.pose)));
        for (si, pose) in s.iter().zip(&poses) {
            let (_, want) = full.iter().find(|(x, _)| x == si).unwrap();
            prop_assert_eq!(pose, want);
        }
        let mut tip = Pose::identity();
        rod.pass(&rod.quad, &q, &zeros, |p| tip = *p.pose);
        prop_assert_eq!(rod.tip_pose(&q), tip);
    }
}

// A random planar rod on which the two passes once differed by 1.3e-12 in F_c: the 6-D coefficients' closed
// forms lost ~1e-11 just above their old 0.1 rad switch, where the planar pass's series did not (both now
// take the series below 1 rad).
#[test]
fn planar_pass_matches_6d_pass_where_the_closed_forms_cancelled() {
    let seed = 7_706_479_913_150_047_301;
    let rod = random_rod(seed, true);
    let (q, qd, g) = random_state(&rod, seed, true);
    let planar = evaluated(&rod, &q, &qd, &g, false);
    assert_terms_close(&rod, &planar, &evaluated(&rod, &q, &qd, &g, true), 1e-12);
    assert_terms_close(&rod, &planar, &oracle::evaluate(&rod, &q, &qd, &g), 1e-12);
}

#[test] // The thesis rod, at rest and at the §9 snapshot: planar pass = 6-D pass = oracle to 1e-12.
fn thesis_planar_pass_matches_6d_pass() {
    let rod = Preset::thesis().build_rod().unwrap();
    let g = Vec3::new(0.0, 0.0, -9.81);
    assert!(rod.is_planar(&g));
    for (q, qd) in [
        ([0.0; 4], [0.0; 4]),
        ([0.5, -0.3, 0.2, 0.01], [0.4, -0.2, 0.1, 0.05]),
        (
            [1.975081, 0.712483, -2.858325, -7.98025e-4],
            [-1.0, 2.0, 0.5, 0.1],
        ),
    ] {
        let planar = evaluated(&rod, &q, &qd, &g, false);
        assert_terms_close(&rod, &planar, &evaluated(&rod, &q, &qd, &g, true), 1e-12);
        assert_terms_close(&rod, &planar, &oracle::evaluate(&rod, &q, &qd, &g), 1e-12);
    }
}

#[test] // The planarity rule: anything out of the x–z plane, however small, takes the 6-D pass.
fn planarity_rule() {
    let g = Vec3::new(0.0, 0.0, -9.81);
    let thesis = Preset::thesis();
    let build = |edit: &dyn Fn(&mut Preset)| {
        let mut p = thesis.clone();
        edit(&mut p);
        p.build_rod().unwrap()
    };
    assert!(build(&|_| {}).is_planar(&g));
    // A base displaced along y, or rotated about y only, keeps the plane.
    assert!(build(&|p| p.rod.base.position_m = [0.1, 0.3, -0.2]).is_planar(&g));
    assert!(build(&|p| p.rod.base.rotation_vector_rad = [0.0, 1.2, 0.0]).is_planar(&g));
    // Gravity with a y component.
    assert!(!build(&|_| {}).is_planar(&Vec3::new(0.0, 1e-12, -9.81)));
    // A 1e-9 m out-of-plane tendon offset.
    let offset = build(&|p| {
        if let TendonPath::Linear { y_tip_m, .. } = &mut p.tendons[0].path {
            *y_tip_m = 1e-9;
        } else {
            panic!("thesis tendon 1 is linear");
        }
    });
    assert!(!offset.is_planar(&g));
    // ... whose terms are exactly the 6-D pass's, and differ from the in-plane rod's.
    let (q, qd) = ([0.5, -0.3, 0.2, 0.01], [0.4, -0.2, 0.1, 0.05]);
    let auto = evaluated(&offset, &q, &qd, &g, false);
    let six = evaluated(&offset, &q, &qd, &g, true);
    assert_eq!(auto.mass, six.mass);
    assert_eq!(auto.tendon_matrix, six.tendon_matrix);
    assert_eq!(auto.gravity, six.gravity);
    // Out-of-plane basis rows and base rotations.
    assert!(!build(&|p| p.rod.basis.torsion = Some(0)).is_planar(&g));
    assert!(!build(&|p| p.rod.basis.bending_z = Some(0)).is_planar(&g));
    assert!(!build(&|p| p.rod.basis.shear_y = Some(0)).is_planar(&g));
    assert!(build(&|p| p.rod.basis.shear_z = Some(1)).is_planar(&g));
    assert!(!build(&|p| p.rod.base.rotation_vector_rad = [0.0, -0.785, 1e-9]).is_planar(&g));
    assert!(!build(&|p| p.rod.base.rotation_vector_rad = [1e-9, -0.785, 0.0]).is_planar(&g));
}

#[test] // One `RodTerms` reused across rods of different sizes keeps its padding zero and the blocks right.
fn terms_reused_across_rod_sizes() {
    let (big, small) = (random_rod(7, false), Preset::thesis().build_rod().unwrap());
    assert!(big.dof() != small.dof() || big.n_tendons() != small.n_tendons());
    let g = Vec3::new(0.0, 0.0, -9.81);
    let mut out = RodTerms::default();
    for rod in [&big, &small, &big] {
        let (q, qd, _) = random_state(rod, 3, true);
        rod.evaluate(&q, &qd, &g, &mut out);
        assert_terms_close(rod, &out, &oracle::evaluate(rod, &q, &qd, &g), 1e-12);
        let (n, nt) = (rod.dof(), rod.n_tendons());
        assert!(out.gravity.iter().skip(n).all(|v| *v == 0.0));
        for a in 0..MAX_DOF {
            for i in 0..MAX_TENDONS {
                assert!(a < n && i < nt || out.tendon_matrix[(a, i)] == 0.0);
            }
        }
    }
}

#[test] // Kinematics are shared only when everything the recursion reads is equal; tendons may differ.
fn shared_kinematics_rule() {
    let thesis = Preset::thesis();
    let rod = thesis.build_rod().unwrap();
    let with = |edit: &dyn Fn(&mut Preset)| {
        let mut p = thesis.clone();
        edit(&mut p);
        p.build_rod().unwrap()
    };
    assert!(rod.shares_planar_kinematics(&rod));
    assert!(rod.shares_planar_kinematics(&with(&|p| p.tendons.truncate(1))));
    assert!(rod.shares_planar_kinematics(&with(&|p| p.rod.material.youngs_modulus_pa *= 2.0)));
    assert!(!rod.shares_planar_kinematics(&with(&|p| p.rod.quadrature_points += 1)));
    assert!(!rod.shares_planar_kinematics(&with(&|p| p.rod.material.density_kg_m3 *= 1.0 + 1e-12)));
    assert!(!rod.shares_planar_kinematics(&with(&|p| p.rod.base.position_m[2] += 1e-9)));
    assert!(!rod.shares_planar_kinematics(&with(&|p| p.rod.magnus_order = 2)));
    // Bit for bit: a base at y = −0 is not the base at y = +0 (a signed zero can reach a result's bits).
    let at = |y: f64| with(&|p| p.rod.base.position_m[1] = y);
    assert!(at(0.0).shares_planar_kinematics(&at(0.0)));
    assert!(!at(0.0).shares_planar_kinematics(&at(-0.0)));
    assert!(!rod.shares_planar_kinematics(&with(&|p| p.rod.basis.elongation = None)));
    // The kinematics alone (one recursion for a plant and its nominal model): the inertia may differ.
    let denser = with(&|p| {
        p.rod.material.density_kg_m3 *= 1.1;
        p.tendons.truncate(2);
    });
    assert!(rod.shares_kinematics(&denser));
    assert!(!rod.shares_kinematics(&with(&|p| p.rod.quadrature_points += 1)));
    assert!(!rod.shares_kinematics(&with(&|p| p.rod.base.position_m[2] += 1e-9)));
    assert!(!rod.shares_kinematics(&with(&|p| p.rod.magnus_order = 2)));
    assert!(!rod.shares_kinematics(&with(&|p| p.rod.basis.elongation = None)));
}

#[test]
#[should_panic(expected = "both rods must be planar")]
fn planar_pair_refuses_a_rod_out_of_the_plane() {
    let rod = Preset::thesis().build_rod().unwrap();
    let (q, mut a, mut b) = ([0.1; 4], RodTerms::default(), RodTerms::default());
    let off_plane = Vec3::new(0.0, 1e-9, -9.81);
    Rod::evaluate_planar_pair(
        [&rod, &rod],
        [&q, &q],
        [&q, &q],
        [&Vec3::zeros(), &off_plane],
        [&mut a, &mut b],
    );
}
