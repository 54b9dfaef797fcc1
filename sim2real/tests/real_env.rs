//! `softrod/RealArm-v0` over the emulated XM430 bus and the synthetic camera filming the digital twin: the
//! real serial/protocol code, the real static solves and the real ArUco tracker on rendered images.
#![cfg(all(feature = "camera", feature = "emulate"))]

use serde_json::json;
use softrod_core::env::{AutoresetMode, EnvError, Seeds, StepBuffers, VecEnv};
use softrod_core::registry;
use softrod_sim2real::env::config::HardwareConfig;
use softrod_sim2real::env::factory::RealArmFactory;
use softrod_sim2real::env::RealArmEnv;

/// Median over the tracked frames (after the first two) of the mean tracked-vs-model marker distance (mm). Budget:
/// the tracker (≤ 0.6 mm per linkage at 0.5 m with σ = 2 noise, docs/hardware.md) plus the motors' lag: the
/// model's tendons move up to ~1 mm per 10 ms step here and the emulated XM430 follows its goal through its
/// 60 rev/min (63 mm/s of tendon), 10 rev/s² profile and P loop. Measured frames 3–6: 0.4–1.1 mm (one run).
const FOLLOW_TOL_MM: f64 = 6.0;
/// Largest single-frame mean distance after the first two frames (mm): a frame in the middle of a fast swing.
const FOLLOW_MAX_MM: f64 = 15.0;
/// Tracked vs true (twin) marker position, per marker (mm): the tracker alone. docs/hardware.md measures ≤ 0.6 mm
/// at 0.5–0.6 m with σ = 2 noise on oblique markers; the margin covers the bent rod's other marker poses.
const TRACKER_TOL_MM: f64 = 1.0;

fn factory() -> RealArmFactory {
    // The emulated Present Current is a stand-in spring (0.05 counts per tick), not a tension model: the
    // operator's ceiling is 2 A.
    let mut hw = HardwareConfig {
        emulate: true,
        enable_torque: true,
        max_current_a: 2.0,
        ..HardwareConfig::default()
    };
    hw.camera.source = softrod_sim2real::env::config::CameraSource::Synthetic;
    RealArmFactory::new(hw, true)
}

fn make(extra: serde_json::Value) -> RealArmEnv {
    let mut cfg = json!({
        "episode_s": 2.0,
        // The emulated Present Current is a stand-in spring (0.05 counts per tick), not a tension model.
        "hardware": {"camera": {"every_steps": 25}, "max_current_a": 2.0},
    });
    if let (Some(c), Some(e)) = (cfg.as_object_mut(), extra.as_object()) {
        for (k, v) in e {
            c.insert(k.clone(), v.clone());
        }
    }
    factory().make_env(&cfg, AutoresetMode::NextStep).unwrap()
}

/// A constant 1 N reference from t = 0, as a reset option (the rod's tendons move by centimetres).
fn step_reference() -> serde_json::Value {
    json!({"reference": {"type": "step", "time_s": 0.0, "tensions_n": [1.0]}})
}

fn slice(env: &RealArmEnv, name: &str) -> (usize, usize) {
    let s = env
        .spec()
        .info_slices
        .iter()
        .find(|s| s.name == name)
        .unwrap_or_else(|| panic!("no info slice {name}"));
    (s.start, s.len)
}

#[test] // The spaces are exactly those of the simulated task with the same config; sim info is a prefix.
fn spaces_equal_the_simulated_task() {
    let env = make(json!({}));
    let pool = softrod_core::batch::thread_pool(1).unwrap();
    let cfg = json!({"episode_s": 2.0});
    let sim = registry::make_batch(registry::GRAV_COMP_V0, 1, &cfg, AutoresetMode::NextStep, pool).unwrap();
    let (r, s) = (env.spec(), sim.spec());
    assert_eq!(r.observation_space, s.observation_space);
    assert_eq!(r.observation_slices, s.observation_slices);
    assert_eq!(r.action_space, s.action_space);
    assert_eq!(r.action_names, s.action_names);
    assert_eq!(r.info_slices[..s.info_slices.len()], s.info_slices[..]);
    assert_eq!(r.max_episode_steps, s.max_episode_steps);
}

#[test] // Pure feedforward (zero residual): the camera-tracked markers follow the model plant's markers.
fn tracked_markers_follow_the_model() {
    let mut env = make(json!({}));
    let mut out = StepBuffers::for_spec(env.spec());
    env.reset(&Seeds::Base(1), Some(&step_reference()), &mut out)
        .unwrap();
    let (seen0, _) = slice(&env, "real_markers_seen");
    let (err, _) = slice(&env, "real_tracking_error_mm");
    let (status, _) = slice(&env, "real_tracking_status");
    assert_eq!(out.info[status], 0.0, "tracking status at reset");
    assert!(out.info[seen0..seen0 + 4].iter().all(|s| *s == 1.0));
    // No bound at reset: the model starts straight and at rest, which is not a static equilibrium of the
    // gravity-loaded rod; the twin (like the real rod) sags as far as the tendons' lengths allow.
    let (enc, _) = slice(&env, "real_tendon_length_encoder_m");
    let (goal, _) = slice(&env, "real_tendon_length_goal_m");
    let zeros = vec![0.0f32; env.spec().action_space.size()];
    let mut errors = Vec::new();
    for step in 1..=150 {
        env.step(&zeros, &mut out).unwrap();
        if step % 25 == 0 {
            errors.push(out.info[err]);
        }
    }
    // The rod moved (tendons by centimetres) and the encoders followed the goals within 5 mm (by the last step
    // the model has slowed down; the profile-limited motors have caught up).
    let moved: f32 = (0..3).map(|i| out.info[goal + i].abs()).fold(0.0, f32::max);
    assert!(moved > 1e-3, "tendon goals barely moved: {moved} m");
    for i in 0..3 {
        let lag = (out.info[enc + i] - out.info[goal + i]).abs();
        assert!(lag < 5e-3, "tendon {i}: encoder {lag} m behind the goal");
    }
    assert!(out.info[seen0..seen0 + 4].iter().all(|s| *s == 1.0));
    eprintln!("tracking error every 25 steps (mm): {errors:?}");
    // The first two frames (steps 25, 50) are still in the transient from the straight start, which is not a
    // static equilibrium: the model swings while the real rod (the twin) sits where its tendon lengths put it,
    // and the motors follow the model's fast first swing at their 60 rev/min, 10 rev/s² profile.
    let mut later: Vec<f64> = errors[2..].iter().map(|e| f64::from(*e)).collect();
    later.sort_by(f64::total_cmp);
    let median = later[later.len() / 2];
    assert!(
        median < FOLLOW_TOL_MM,
        "median {median} mm from the model's: {errors:?}"
    );
    assert!(later.iter().all(|e| *e < FOLLOW_MAX_MM), "{errors:?}");
    // The last step tracked a frame of the twin's current pose: the tracker alone against the truth.
    let tracked = env.tracking().clone();
    let truth = env
        .camera_mut()
        .unwrap()
        .twin_camera_mut()
        .unwrap()
        .true_marker_positions_m();
    for k in 0..4 {
        let d_mm = (tracked.positions_m[k] - truth[k + 1]).norm() * 1e3;
        eprintln!("marker {}: tracked vs true {d_mm:.3} mm", k + 1);
        assert!(d_mm < TRACKER_TOL_MM, "marker {}: {d_mm} mm", k + 1);
    }
}

#[test] // A marker left out of the images is masked (seen = 0, position 0), never invented.
fn lost_marker_is_masked() {
    let mut env = make(
        json!({"hardware": {"camera": {"every_steps": 1, "hidden_markers": [2]}, "max_current_a": 2.0}}),
    );
    let mut out = StepBuffers::for_spec(env.spec());
    env.reset(&Seeds::None, None, &mut out).unwrap();
    let (seen, _) = slice(&env, "real_markers_seen");
    let (pos, _) = slice(&env, "real_markers_tracked");
    assert_eq!(&out.info[seen..seen + 4], &[1.0, 0.0, 1.0, 1.0]);
    assert_eq!(&out.info[pos + 3..pos + 6], &[0.0, 0.0, 0.0]);
    assert!(out.info[pos + 9..pos + 12].iter().any(|v| *v != 0.0));
}

#[test] // A motor that stops answering: the step fails naming the cause, and torque is off.
fn silent_motor_is_an_error_and_torque_goes_off() {
    let mut env = make(json!({}));
    let mut out = StepBuffers::for_spec(env.spec());
    env.reset(&Seeds::None, None, &mut out).unwrap();
    let emu = env.emulator().unwrap().clone();
    assert!(emu.motor(1).unwrap().torque_enabled);
    emu.drop_next_replies(1_000);
    let e = env.step(&[0.0; 3], &mut out).unwrap_err();
    assert!(matches!(e, EnvError::Backend(_)), "{e}");
    eprintln!("error: {e}");
    for id in 1..=3 {
        assert!(
            !emu.motor(id).unwrap().torque_enabled,
            "motor {id} still has torque"
        );
    }
}

#[test] // One arm, one batch: a second make while the first lives is refused; after close it works.
fn second_batch_is_refused_while_the_arm_is_in_use() {
    let f = factory();
    let cfg = json!({"hardware": {"camera": {"source": "none"}}});
    let mut a = f.make_env(&cfg, AutoresetMode::NextStep).unwrap();
    let e = f.make_env(&cfg, AutoresetMode::NextStep).err().unwrap();
    assert!(e.to_string().contains("in use"), "{e}");
    a.close();
    f.make_env(&cfg, AutoresetMode::NextStep).unwrap();
}

#[test] // Bad actions are refused before anything reaches the motors.
fn bad_actions_are_refused() {
    let mut env = make(json!({"hardware": {"camera": {"source": "none"}}}));
    let mut out = StepBuffers::for_spec(env.spec());
    env.reset(&Seeds::None, None, &mut out).unwrap();
    assert!(matches!(
        env.step(&[0.0; 2], &mut out),
        Err(EnvError::InvalidRequest(_))
    ));
    assert!(matches!(
        env.step(&[f32::NAN, 0.0, 0.0], &mut out),
        Err(EnvError::InvalidRequest(_))
    ));
}

#[test] // The operator's limits are the ceiling: a client asking for more current than `serve` allows is refused
        // with invalid_config naming the field and the operator's value, and nothing is opened.
fn a_client_cannot_widen_the_operator_limits() {
    let f = factory();
    let e = f
        .make_env(
            &json!({"hardware": {"max_current_a": 100.0}}),
            AutoresetMode::NextStep,
        )
        .err()
        .unwrap();
    match e {
        EnvError::InvalidConfig(m) => assert!(
            m.contains("hardware.max_current_a") && m.contains("operator's value is 2"),
            "{m}"
        ),
        other => panic!("{other}"),
    }
    // The refusal did not take the arm: a valid batch opens.
    f.make_env(
        &json!({"hardware": {"camera": {"source": "none"}}}),
        AutoresetMode::NextStep,
    )
    .unwrap();
}

#[test] // A model explosion (a 5 kN reference pull with tensions allowed up to 100 kN) truncates the episode as in
        // simulation; the exploded model's goals are never written, and torque goes off.
fn a_model_explosion_writes_no_goal_and_turns_torque_off() {
    let mut env =
        make(json!({"tension_max_n": 1e5, "hardware": {"camera": {"source": "none"}, "max_current_a": 2.0}}));
    let mut out = StepBuffers::for_spec(env.spec());
    let wild = json!({"reference": {"type": "step", "time_s": 0.0, "tensions_n": [5e4]}});
    env.reset(&Seeds::Base(2), Some(&wild), &mut out).unwrap();
    let emu = env.emulator().unwrap().clone();
    let (goal_slice, _) = slice(&env, "real_goal_ticks");
    let mut truncated = false;
    for _ in 0..50 {
        let before: Vec<i32> = (1..=3).map(|id| emu.motor(id).unwrap().goal_ticks).collect();
        match env.step(&[1.0; 3], &mut out) {
            Ok(()) if out.truncated[0] == 1 => {
                assert!(env.model().failure().is_some(), "truncated without a failure");
                let after: Vec<i32> = (1..=3).map(|id| emu.motor(id).unwrap().goal_ticks).collect();
                assert_eq!(before, after, "the exploded model's goals reached the motors");
                let reported: Vec<i32> = out.info[goal_slice..goal_slice + 3]
                    .iter()
                    .map(|v| *v as i32)
                    .collect();
                assert_eq!(reported, after, "info reports the goals the motors hold");
                truncated = true;
                break;
            }
            Ok(()) => {}
            Err(e) => panic!("the step failed instead of truncating: {e}"),
        }
    }
    for id in 1..=3 {
        assert!(
            !emu.motor(id).unwrap().torque_enabled,
            "motor {id} still has torque"
        );
    }
    assert!(truncated, "the model never exploded within 50 steps");
}
