//! Static physics of the rod engine: the reference solves of `docs/model.md` §11, analytic solutions
//! (constant-curvature tendon bending, Euler–Bernoulli cantilever), out-of-plane bending of a 3D basis, and
//! convergence under refinement of quadrature and basis.

use softrod_core::control::bounded_least_squares;
use softrod_core::equilibrium::{rod_equilibrium, static_feedforward};
use softrod_core::math::Vec3;
use softrod_core::preset::Preset;
use softrod_core::rod::{BasePose, Rod, RodTerms, StrainBasis, MAX_DOF, MAX_TENDONS};
use softrod_core::statics::StaticsConfig;
use softrod_core::tendon::{Tendon, TendonPath};

const G: [f64; 3] = [0.0, 0.0, -9.81];

fn thesis() -> Rod {
    Preset::thesis().build_rod().unwrap()
}

fn solve(rod: &Rod, tensions: &[f64], g: [f64; 3]) -> Vec<f64> {
    rod_equilibrium(
        rod,
        tensions,
        Vec3::from(g),
        &vec![0.0; rod.dof()],
        &StaticsConfig::default(),
    )
    .expect("static solve converges")
    .0
}

#[test] // model.md §11 statics, gravity only: q and the tip to the 6–7 printed digits (≈ 1e-6 relative).
fn thesis_gravity_only_equilibrium() {
    let rod = thesis();
    let q = solve(&rod, &[0.0, 0.0, 0.0], G);
    for (got, want) in q.iter().zip([1.975081, 0.712483, -2.858325, -7.98025e-4]) {
        assert!(
            (got - want).abs() <= 1e-6 * want.abs() + 6e-7,
            "q {got} vs {want}"
        );
    }
    let tip = rod.tip_pose(&q).pos;
    assert!(
        (tip.x - 0.321997).abs() < 6e-7 && (tip.z + 0.028877).abs() < 6e-7,
        "tip {tip}"
    );
}

#[test] // model.md §11 statics, no gravity, 2 N on the linear tendon (u = −2): q and tip.
fn thesis_tendon_only_equilibrium() {
    let rod = thesis();
    let q = solve(&rod, &[2.0, 0.0, 0.0], [0.0; 3]);
    for (got, want) in q.iter().zip([-0.272496, -0.665480, -0.650189, -9.543e-3]) {
        assert!(
            (got - want).abs() <= 1e-6 * want.abs() + 6e-7,
            "q {got} vs {want}"
        );
    }
    let tip = rod.tip_pose(&q).pos;
    assert!(
        (tip.x - 0.160056).abs() < 6e-7 && (tip.z - 0.303211).abs() < 6e-7,
        "tip {tip}"
    );
}

#[test] // model.md §11: the gravity-compensating tensions at q = 0 (bending rows of −B T + F_g = 0) are
        // (10.166, 7.432, 1.341) N, to the 4 printed decimals.
fn thesis_compensating_tensions_at_rest() {
    let rod = thesis();
    let mut terms = RodTerms::default();
    rod.evaluate(&[0.0; 4], &[0.0; 4], &Vec3::from(G), &mut terms);
    let mut a = [[0.0; MAX_TENDONS]; MAX_DOF];
    let mut b = [0.0; MAX_DOF];
    for r in 0..3 {
        for i in 0..3 {
            a[r][i] = terms.tendon_matrix[(r, i)];
        }
        b[r] = terms.gravity[r];
    }
    let f = bounded_least_squares(&a, &b, 3, 3, 50.0);
    assert!(!f.saturated);
    for (got, want) in f.tensions.iter().zip([10.166, 7.432, 1.341]) {
        assert!((got - want).abs() < 6e-4, "T {got} vs {want}");
    }
}

#[test] // The static feedforward holds the plant's bending coordinates at the reference's (straight) to 1e-8
        // with all tensions positive; the tendons' pull compresses the free elongation DOF (the thesis'
        // remaining error), by about B₄·T / K₄₄ ≈ 9%.
fn thesis_static_feedforward_straight() {
    let rod = thesis();
    let sol = static_feedforward(
        &rod,
        &[0, 1, 2],
        &[0.0; 4],
        Vec3::from(G),
        50.0,
        &StaticsConfig::default(),
    )
    .unwrap();
    assert!(!sol.saturated);
    assert!(
        sol.q_plant[..3].iter().all(|v| v.abs() < 1e-8),
        "{:?}",
        sol.q_plant
    );
    assert!(sol.tensions_n.iter().all(|t| *t > 0.0), "{:?}", sol.tensions_n);
    assert!(
        sol.q_plant[3] < -0.05 && sol.q_plant[3] > -0.15,
        "compression {}",
        sol.q_plant[3]
    );
}

fn uniform_rod(
    basis: StrainBasis,
    radius_m: f64,
    e_pa: f64,
    rotation: [f64; 3],
    tendons: Vec<Tendon>,
) -> Rod {
    let mut p = Preset::thesis().rod;
    p.section.radius_base_m = radius_m;
    p.section.radius_tip_m = radius_m;
    p.material.youngs_modulus_pa = e_pa;
    p.basis = basis;
    p.base = BasePose {
        rotation_vector_rad: rotation,
        position_m: [0.0; 3],
    };
    Rod::new(p, tendons).unwrap()
}

#[test] // A uniform rod with a constant-offset tendon bends with constant curvature T·d/EI (exact in GVS,
        // elongation included): every higher-order bending coefficient vanishes, to 1e-9.
fn constant_offset_tendon_gives_constant_curvature() {
    let (r, e, d, t) = (0.01, 425e3, 0.006, 0.3);
    let basis = StrainBasis {
        bending_y: Some(3),
        elongation: Some(1),
        ..Default::default()
    };
    let tendon = Tendon {
        name: "c".into(),
        path: TendonPath::Constant { y_m: 0.0, z_m: d },
    };
    let rod = uniform_rod(basis, r, e, [0.0; 3], vec![tendon]);
    // Tight tolerances: the default ‖R‖ ≤ 1e-10 N·m would limit κ to ~1e-7 relative (EI ≈ 3e-3 N·m²).
    let tight = StaticsConfig {
        residual_tol: 1e-15,
        step_rtol: 1e-14,
        ..StaticsConfig::default()
    };
    let q = rod_equilibrium(&rod, &[t], Vec3::zeros(), &[0.0; 6], &tight)
        .unwrap()
        .0;
    let ei = e * std::f64::consts::PI * r.powi(4) / 4.0;
    let l = rod.params().length_m;
    // Pulling a tendon at +z bends the rod toward +z: κ_y = −T d / EI (right-hand rule about y).
    let kappa = q[0] / l;
    assert!(
        (kappa + t * d / ei).abs() < 1e-9 * (t * d / ei),
        "κ = {kappa}, T d / EI = {}",
        t * d / ei
    );
    for c in &q[1..4] {
        assert!(c.abs() < 1e-9, "higher orders {:?}", q);
    }
    // ε = −T / EA (the tendon compresses the rod).
    let ea = e * std::f64::consts::PI * r * r;
    assert!(
        (q[4] + t / ea).abs() < 1e-9 * t / ea && q[5].abs() < 1e-12,
        "{q:?}"
    );
}

#[test] // A uniform horizontal cantilever under a small gravity load: tip deflection w L⁴ / 8EI
        // (Euler–Bernoulli) within 1% (here δ/L ≈ 1e-3, so geometric nonlinearity is ~1e-6).
fn cantilever_matches_euler_bernoulli() {
    let (r, e) = (0.01, 5e8);
    let basis = StrainBasis {
        bending_y: Some(2),
        elongation: Some(0),
        ..Default::default()
    };
    let rod = uniform_rod(basis, r, e, [0.0; 3], vec![]);
    let q = solve(&rod, &[], G);
    let tip = rod.tip_pose(&q).pos;
    let l = rod.params().length_m;
    let w = 1080.0 * std::f64::consts::PI * r * r * 9.81;
    let ei = e * std::f64::consts::PI * r.powi(4) / 4.0;
    let delta = w * l.powi(4) / (8.0 * ei);
    assert!(
        delta / l > 5e-4 && delta / l < 5e-3,
        "small load: δ/L = {}",
        delta / l
    );
    assert!(
        (-tip.z - delta).abs() < 0.01 * delta,
        "tip sag {} vs EB {delta}",
        -tip.z
    );
}

#[test] // A 3D basis with a tendon offset along +y bends the rod out of the x–z plane toward +y
        // (about −z), and a tendon at +z stays in plane: out-of-plane displacement < 1e-12.
fn lateral_offset_bends_out_of_plane() {
    let basis = StrainBasis {
        torsion: Some(0),
        bending_y: Some(2),
        bending_z: Some(2),
        elongation: Some(0),
        ..Default::default()
    };
    let lateral = Tendon {
        name: "y".into(),
        path: TendonPath::Constant { y_m: 0.008, z_m: 0.0 },
    };
    let inplane = Tendon {
        name: "z".into(),
        path: TendonPath::Constant { y_m: 0.0, z_m: 0.008 },
    };
    let rod = uniform_rod(basis, 0.01, 425e3, [0.0; 3], vec![lateral, inplane]);
    let q = solve(&rod, &[1.0, 0.0], [0.0; 3]);
    let tip = rod.tip_pose(&q).pos;
    assert!(tip.y > 0.01, "pulled toward +y: tip {tip}");
    assert!(tip.z.abs() < 1e-12, "no in-plane bending: tip {tip}");
    let q = solve(&rod, &[0.0, 1.0], [0.0; 3]);
    let tip = rod.tip_pose(&q).pos;
    assert!(tip.y.abs() < 1e-12 && tip.z > 0.01, "in plane: tip {tip}");
}

#[test] // The thesis sag converges as quadrature points and basis order grow (differences shrink), and the
        // order-2 basis is within 0.3 mm (tip) of the exact continuum solution (docs/model.md §11: tip (0.32223, −0.02905)).
fn converges_under_refinement() {
    let p = Preset::thesis();
    let tip_for = |n_quad: usize, order: u32| {
        let mut rp = p.rod.clone();
        rp.quadrature_points = n_quad;
        rp.basis.bending_y = Some(order);
        let rod = Rod::new(rp, p.tendons.clone()).unwrap();
        rod.tip_pose(&solve(&rod, &[0.0; 3], G)).pos
    };
    let quads: Vec<Vec3> = [5, 7, 11, 15, 21].iter().map(|n| tip_for(*n, 2)).collect();
    let dq: Vec<f64> = quads.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
    assert!(
        dq.windows(2).all(|d| d[1] <= d[0] * 1.01 + 1e-12),
        "quadrature differences {dq:?}"
    );
    assert!(dq[dq.len() - 1] < 1e-6, "quadrature converged: {dq:?}");
    let orders: Vec<Vec3> = (1..=5).map(|o| tip_for(11, o)).collect();
    let exact = Vec3::new(0.32223, 0.0, -0.02905);
    let errs: Vec<f64> = orders.iter().map(|t| (t - exact).norm()).collect();
    assert!(
        errs[1] < 3e-4,
        "order 2 within 0.3 mm of the continuum solution: {errs:?}"
    );
    assert!(errs[4] < errs[0], "higher order closer: {errs:?}");
    let d: Vec<f64> = orders.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
    assert!(d[3] < d[0], "basis differences shrink: {d:?}");
}
