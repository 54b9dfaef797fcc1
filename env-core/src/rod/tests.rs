//! Rod tests: the reference numbers of `notes/gvs-sorosim.md` §9 (an independent numpy replica of
//! SoRoSim's equations) and finite-difference checks of every derivative the pass computes.

use super::*;
use crate::preset::Preset;
use crate::tendon::TendonPath;
use proptest::prelude::*;

/// Compares `got` with a reference printed as `want`, to half a unit in its last printed digit
/// (plus 1e-9 relative slack for the replica's own rounding).
fn assert_printed(got: f64, want: &str, what: &str) {
    let w: f64 = want.parse().unwrap();
    let (mantissa, exp) = match want.find(['e', 'E']) {
        Some(i) => (&want[..i], want[i + 1..].parse::<i32>().unwrap()),
        None => (want, 0),
    };
    let decimals = mantissa.find('.').map(|i| mantissa.len() - i - 1).unwrap_or(0) as i32;
    let tol = 0.5 * 10f64.powi(exp - decimals) + 1e-9 * w.abs();
    assert!(
        (got - w).abs() <= tol,
        "{what}: got {got:.10e}, want {want} (±{tol:.1e})"
    );
}

fn thesis() -> Rod {
    Preset::thesis().build_rod().unwrap()
}

fn terms(rod: &Rod, q: &[f64], qd: &[f64], g: &Vec3) -> RodTerms {
    let mut t = RodTerms::default();
    rod.evaluate(q, qd, g, &mut t);
    t
}

const G: [f64; 3] = [0.0, 0.0, -9.81];

#[test] // §9: K (bending block and K₄₄), D = 3η/E · K, total mass.
fn thesis_stiffness_damping_mass() {
    let rod = thesis();
    let k = rod.stiffness();
    let want = [
        ["3.009984e-2", "7.280417e-3", "2.982177e-3"],
        ["7.280417e-3", "2.982177e-3", "1.579362e-3"],
        ["2.982177e-3", "1.579362e-3", "9.751201e-4"],
    ];
    for i in 0..3 {
        for j in 0..3 {
            assert_printed(k[(i, j)], want[i][j], &format!("K[{i}][{j}]"));
        }
        assert_eq!(k[(i, 3)], 0.0);
    }
    assert_printed(k[(3, 3)], "74.53698", "K44");
    assert_printed(rod.damping()[(0, 0)], "2.124695e-3", "D11");
    assert_printed(rod.damping()[(3, 3)], "5.261434", "D44");
    let beta = 3.0 * 1e4 / 425e3;
    assert!(
        (rod.damping() - rod.stiffness() * beta).abs().max() < 1e-12,
        "D = βK with ν = 0.5"
    );
    assert_printed(rod.mass_kg(), "0.189412", "total mass");
}

#[test] // §9: M(0), F_g(0), B(0), tendon lengths and tip pose at q = 0.
fn thesis_terms_at_rest() {
    let rod = thesis();
    let z = [0.0; 4];
    let t = terms(&rod, &z, &z, &Vec3::from(G));
    let m = [
        ["4.979807e-4", "1.271421e-4", "5.103274e-5"],
        ["1.271421e-4", "3.403055e-5", "1.413180e-5"],
        ["5.103274e-5", "1.413180e-5", "6.020214e-6"],
    ];
    for i in 0..3 {
        for j in 0..3 {
            assert_printed(t.mass[(i, j)], m[i][j], &format!("M[{i}][{j}]"));
        }
        assert!(t.mass[(i, 3)].abs() < 1e-15, "no bending/axial coupling at q = 0");
    }
    assert_printed(t.mass[(3, 3)], "4.336094e-3", "M44");
    for (i, w) in ["4.2262e-2", "9.034e-3", "3.229e-3", "-0.159836"]
        .iter()
        .enumerate()
    {
        assert_printed(t.gravity[i], w, &format!("F_g[{i}]"));
    }
    let b = [
        ["7.493351e-3", "-4.563438e-3", "0"],
        ["2.497784e-3", "-2.281719e-3", "4.468790e-4"],
        ["1.248892e-3", "-1.354411e-3", "4.468790e-4"],
        ["0.3556844", "0.3555784", "0.3557250"],
    ];
    for i in 0..4 {
        for j in 0..3 {
            assert_printed(t.tendon_matrix[(i, j)], b[i][j], &format!("B[{i}][{j}]"));
        }
    }
    for (i, w) in ["0.3563159", "0.3564223", "0.3562752"].iter().enumerate() {
        assert_printed(t.tendon_lengths[i], w, &format!("l[{i}]"));
    }
    let tip = rod.tip_pose(&z);
    assert_printed(tip.pos.x, "0.251830", "tip x");
    assert_printed(tip.pos.y, "0", "tip y");
    assert_printed(tip.pos.z, "0.251630", "tip z");
    assert!(t.coriolis.norm() == 0.0);
}

const Q_SNAP: [f64; 4] = [0.5, -0.3, 0.2, 0.01];
const QD_SNAP: [f64; 4] = [0.4, -0.2, 0.1, 0.05];

#[test] // §9 nonzero snapshot: tip pose, tip Jacobian rows, F_g, Coriolis, ψ_tip, tendon lengths.
fn thesis_snapshot_nonzero_state() {
    let rod = thesis();
    let t = terms(&rod, &Q_SNAP, &QD_SNAP, &Vec3::from(G));
    let nodes = rod.node_states(&Q_SNAP, &QD_SNAP);
    let tip = nodes.last().unwrap();
    assert_printed(tip.pose.pos.x, "0.3009212", "tip x");
    assert_printed(tip.pose.pos.z, "0.192164", "tip z");
    assert_printed(tip.pose.rot[(0, 0)], "0.9329287", "R11");
    assert_printed(tip.pose.rot[(0, 2)], "-0.3600611", "R13");
    let j = &tip.jacobian;
    for (c, w) in ["1", "0.5", "0.333333", "0"].iter().enumerate() {
        assert_printed(j[(1, c)], w, &format!("J_ang_y[{c}]"));
    }
    for (c, w) in ["0.0234821", "0.005862", "0.0023455", "0.3464641"]
        .iter()
        .enumerate()
    {
        assert_printed(j[(3, c)], w, &format!("J_lin_x[{c}]"));
    }
    for (c, w) in ["-0.1774349", "-0.0594632", "-0.0298096", "0.0702231"]
        .iter()
        .enumerate()
    {
        assert_printed(j[(5, c)], w, &format!("J_lin_z[{c}]"));
    }
    for (i, w) in ["4.97311e-2", "1.09496e-2", "3.9891e-3", "-0.1391492"]
        .iter()
        .enumerate()
    {
        assert_printed(t.gravity[i], w, &format!("F_g[{i}]"));
    }
    for (i, w) in ["-1.71737e-5", "-4.5894e-6", "-1.8961e-6", "8.59812e-5"]
        .iter()
        .enumerate()
    {
        assert_printed(t.coriolis[i], w, &format!("F_c[{i}]"));
    }
    for (i, w) in ["0", "0", "0", "6.1946e-3", "0", "9.825e-4"].iter().enumerate() {
        assert_printed(tip.jdot_qd[i], w, &format!("psi_tip[{i}]"));
    }
    for (i, w) in ["0.363120", "0.358110", "0.359788"].iter().enumerate() {
        assert_printed(t.tendon_lengths[i], w, &format!("l[{i}]"));
    }
}

/// A 3D rod (torsion, both bendings, elongation, shear z) with out-of-plane tendons, for derivative checks
/// away from the planar special case.
fn rod_3d(magnus_order: u8, family: BasisFamily) -> Rod {
    let mut p = Preset::thesis();
    p.rod.magnus_order = magnus_order;
    p.rod.basis = StrainBasis {
        family,
        torsion: Some(1),
        bending_y: Some(2),
        bending_z: Some(1),
        elongation: Some(0),
        shear_z: Some(0),
        ..StrainBasis::default()
    };
    let mut tendons = p.tendons.clone();
    tendons.push(crate::tendon::Tendon {
        name: "lateral".into(),
        path: TendonPath::Sinusoid {
            amplitude_y_m: 0.004,
            amplitude_z_m: 0.002,
            half_waves: 1.5,
            phase_rad: 0.3,
            offset_y_m: 0.003,
            offset_z_m: -0.001,
        },
    });
    Rod::new(p.rod, tendons).unwrap()
}

fn state(n: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (
        prop::collection::vec(-1.0f64..1.0, n),
        prop::collection::vec(-1.0f64..1.0, n),
    )
        .prop_map(|(q, qd)| (q.iter().map(|v| v * 0.8).collect(), qd))
}

fn perturbed(q: &[f64], dir: &[f64], eps: f64) -> Vec<f64> {
    q.iter().zip(dir).map(|(a, b)| a + eps * b).collect()
}

fn unit_vec(n: usize, j: usize) -> Vec<f64> {
    let mut e = vec![0.0; n];
    e[j] = 1.0;
    e
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    /// J vs g: g⁻¹ ∂g/∂qⱼ = hat(Jⱼ) at every node (central differences, ε = 1e-6, tolerance 1e-7).
    #[test]
    fn jacobian_vs_finite_difference_of_pose((q, _qd) in state(9), order in prop::sample::select(vec![2u8, 4])) {
        let rod = rod_3d(order, BasisFamily::Legendre);
        let n = rod.dof();
        let eps = 1e-6;
        let nodes = rod.node_states(&q, &vec![0.0; n]);
        for j in 0..n {
            let e = unit_vec(n, j);
            let np = rod.node_states(&perturbed(&q, &e, eps), &vec![0.0; n]);
            let nm = rod.node_states(&perturbed(&q, &e, -eps), &vec![0.0; n]);
            for k in 0..nodes.len() {
                let ginv = nodes[k].pose.inverse().to_homogeneous();
                let d = ginv * (np[k].pose.to_homogeneous() - nm[k].pose.to_homogeneous()) / (2.0 * eps);
                let col = nodes[k].jacobian.column(j).into_owned();
                let want = crate::math::hat(&crate::math::Vec6::from_iterator(col.iter().copied()));
                prop_assert!((d - want).abs().max() < 1e-7, "node {k} column {j}: {d} vs {want}");
            }
        }
    }

    /// J̇q̇ vs a central difference of J·q̇ along q̇ (tolerance 1e-7), at every node.
    #[test]
    fn jdot_qd_vs_finite_difference((q, qd) in state(9), order in prop::sample::select(vec![2u8, 4])) {
        let rod = rod_3d(order, BasisFamily::Monomial);
        let eps = 1e-6;
        let nodes = rod.node_states(&q, &qd);
        let np = rod.node_states(&perturbed(&q, &qd, eps), &qd);
        let nm = rod.node_states(&perturbed(&q, &qd, -eps), &qd);
        for k in 0..nodes.len() {
            let qv = nalgebra::DVector::from_column_slice(&qd);
            let fd = (&np[k].jacobian * &qv - &nm[k].jacobian * &qv) / (2.0 * eps);
            let want = nodes[k].jdot_qd;
            for i in 0..6 {
                prop_assert!((fd[i] - want[i]).abs() < 1e-7, "node {k} row {i}: {} vs {}", fd[i], want[i]);
            }
        }
    }

    /// B vs ∂l/∂q (1e-8), ∂(Bu)/∂q vs FD of B u (1e-7) and symmetric (1e-12),
    /// F_g vs −∂V_g/∂q (1e-9), and q̇ᵀ(Ṁ − 2C)q̇ = 0 (1e-8 of the scale q̇ᵀṀq̇).
    #[test]
    fn force_derivatives_vs_finite_difference((q, qd) in state(9)) {
        let rod = rod_3d(4, BasisFamily::Monomial);
        let n = rod.dof();
        let nt = rod.n_tendons();
        let g = Vec3::new(0.5, -2.0, -9.81);
        let eps = 1e-6;
        let t = terms(&rod, &q, &qd, &g);
        let u: Vec<f64> = (0..nt).map(|i| -1.0 - i as f64).collect();
        let jac = rod.tendon_force_jacobian(&q, &u);
        for j in 0..n {
            let e = unit_vec(n, j);
            let tp = terms(&rod, &perturbed(&q, &e, eps), &qd, &g);
            let tm = terms(&rod, &perturbed(&q, &e, -eps), &qd, &g);
            for i in 0..nt {
                let fd = (tp.tendon_lengths[i] - tm.tendon_lengths[i]) / (2.0 * eps);
                prop_assert!((fd - t.tendon_matrix[(j, i)]).abs() < 1e-8, "B[{j}][{i}]");
            }
            let fbp = rod.tendon_force(&tp, &u);
            let fbm = rod.tendon_force(&tm, &u);
            for a in 0..n {
                let fd = (fbp[a] - fbm[a]) / (2.0 * eps);
                prop_assert!((fd - jac[(a, j)]).abs() < 1e-7, "d(Bu)[{a}]/dq[{j}]: {fd} vs {}", jac[(a, j)]);
            }
            let vp = rod.gravity_potential(&perturbed(&q, &e, eps), &g);
            let vm = rod.gravity_potential(&perturbed(&q, &e, -eps), &g);
            prop_assert!((-(vp - vm) / (2.0 * eps) - t.gravity[j]).abs() < 1e-9, "F_g[{j}]");
        }
        for a in 0..n { for c in 0..n {
            prop_assert!((jac[(a, c)] - jac[(c, a)]).abs() < 1e-12);
        } }
        let tp = terms(&rod, &perturbed(&q, &qd, eps), &qd, &g);
        let tm = terms(&rod, &perturbed(&q, &qd, -eps), &qd, &g);
        let mut mdot = 0.0;
        let mut fc = 0.0;
        for a in 0..n {
            fc += qd[a] * t.coriolis[a];
            for c in 0..n {
                mdot += qd[a] * (tp.mass[(a, c)] - tm.mass[(a, c)]) / (2.0 * eps) * qd[c];
            }
        }
        // C q̇ = −F_c, so q̇ᵀ(Ṁ − 2C)q̇ = q̇ᵀṀq̇ + 2 q̇ᵀF_c.
        prop_assert!((mdot + 2.0 * fc).abs() < 1e-8 * (1.0 + mdot.abs()), "q̇ᵀ(Ṁ−2C)q̇ = {}", mdot + 2.0 * fc);
    }

    /// M is symmetric positive definite at random states.
    #[test]
    fn mass_matrix_is_spd((q, qd) in state(9)) {
        let rod = rod_3d(4, BasisFamily::Legendre);
        let n = rod.dof();
        let t = terms(&rod, &q, &qd, &Vec3::zeros());
        let m = t.mass.view((0, 0), (n, n)).into_owned();
        prop_assert!((&m - m.transpose()).abs().max() < 1e-15);
        let eig = m.symmetric_eigenvalues();
        prop_assert!(eig.iter().all(|e| *e > 0.0), "eigenvalues {eig}");
    }
}

#[test] // Monomial and Legendre bases of the same order span the same space: identical tip pose for q_mono = T q_leg.
fn legendre_and_monomial_give_same_shape() {
    let mono = thesis();
    let mut p = Preset::thesis();
    p.rod.basis.family = BasisFamily::Legendre;
    let leg = Rod::new(p.rod, p.tendons).unwrap();
    // §9: the gravity-only equilibrium in both coordinates has the same tip.
    let qm = [1.975081, 0.712483, -2.858325, -7.98025e-4];
    let ql = [1.378547, -1.072921, -0.476388, -7.98025e-4];
    let a = mono.tip_pose(&qm).pos;
    let b = leg.tip_pose(&ql).pos;
    assert!((a - b).norm() < 1e-6, "{a} vs {b}");
}

#[test] // Invalid parameters are rejected with the field named.
fn invalid_parameters_name_the_field() {
    let mut p = Preset::thesis();
    p.rod.section.radius_base_m = -0.01;
    let e = Rod::new(p.rod.clone(), p.tendons.clone())
        .unwrap_err()
        .to_string();
    assert!(e.contains("rod.section.radius_base_m"), "{e}");
    let mut p = Preset::thesis();
    p.rod.material.youngs_modulus_pa = 0.0;
    assert!(Rod::new(p.rod, p.tendons)
        .unwrap_err()
        .to_string()
        .contains("youngs_modulus_pa"));
    let mut p = Preset::thesis();
    p.rod.material.density_kg_m3 = f64::NAN;
    assert!(Rod::new(p.rod, p.tendons)
        .unwrap_err()
        .to_string()
        .contains("density_kg_m3"));
    assert!(Preset::named("nope")
        .unwrap_err()
        .to_string()
        .contains("unknown preset"));
}

#[test] // Forward kinematics at arbitrary s agrees with the quadrature nodes where they coincide (s = 0.5, 1):
        // the extra points split Magnus intervals, so agreement is to the Magnus truncation error (1e-6 m here).
fn kinematic_grid_matches_nodes() {
    let rod = thesis();
    let grid = rod.kinematic_grid(&[0.0, 0.25, 0.5, 0.75, 1.0]).unwrap();
    let mut poses = [Pose::identity(); 5];
    rod.poses(&grid, &Q_SNAP, &mut poses);
    let nodes = rod.node_states(&Q_SNAP, &[0.0; 4]);
    let d_mid = (poses[2].pos - nodes[6].pose.pos).norm();
    let d_tip = (poses[4].pos - nodes[12].pose.pos).norm();
    assert!(d_mid < 1e-6 && d_tip < 1e-6, "mid {d_mid:e} m, tip {d_tip:e} m");
    assert!((poses[0].pos).norm() == 0.0);
}
