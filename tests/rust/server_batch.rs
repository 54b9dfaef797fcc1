//! Across crates: a GravComp batch made and stepped through the server's request handler and binary frames
//! returns exactly (bit for bit) what the same batch returns in-process, and the server's errors name the cause.

use serde_json::json;
use softrod_core::batch::thread_pool;
use softrod_core::env::{AutoresetMode, NoteCode, Seeds, StepBuffers};
use softrod_core::registry::{make_batch, GRAV_COMP_V0};
use softrod_server::core_tasks::core_factory;
use softrod_server::frame::{decode_reply, encode_reset_request, encode_step_request};
use softrod_server::handler::{Handler, ServerLimits};
use softrod_server::keys::Endpoint;
use softrod_server::messages::{ErrorCode, ErrorReply, MakeReply};

fn actions(n: usize, k: usize) -> Vec<f32> {
    (0..n * 3)
        .map(|i| ((i * 13 + k * 7) % 11) as f32 / 10.0 - 0.5)
        .collect()
}

#[test] // The wire adds nothing and loses nothing: 40 steps of 4 envs, observations, rewards, flags and info equal.
fn wire_batch_equals_in_process_batch() {
    let pool = thread_pool(2).unwrap();
    let handler = Handler::new(
        "e2e",
        core_factory().unwrap(),
        pool.clone(),
        ServerLimits::default(),
    );
    let config = json!({"episode_s": 0.2});
    let make = json!({"task_id": GRAV_COMP_V0, "num_envs": 4, "config": config, "autoreset": "next_step"});
    let reply: MakeReply = serde_json::from_slice(
        &handler
            .handle(Endpoint::Make, make.to_string().as_bytes())
            .unwrap(),
    )
    .unwrap();
    let handle = u64::from_str_radix(&reply.handle, 16).unwrap();
    let mut local = make_batch(GRAV_COMP_V0, 4, &config, AutoresetMode::NextStep, pool).unwrap();
    assert_eq!(&reply.spec, local.spec());
    let mut out = StepBuffers::for_spec(local.spec());
    local.reset(&Seeds::Base(21), None, &mut out).unwrap();
    let req = encode_reset_request(handle, 4, &Seeds::Base(21), None).unwrap();
    let wire = decode_reply(&handler.handle(Endpoint::Reset, &req).unwrap()).unwrap();
    assert_eq!(wire.buffers.obs, out.obs);
    for k in 0..40 {
        let a = actions(4, k);
        local.step(&a, &mut out).unwrap();
        let req = encode_step_request(handle, 4, 3, &a).unwrap();
        let wire = decode_reply(&handler.handle(Endpoint::Step, &req).unwrap()).unwrap();
        assert_eq!(wire.buffers.obs, out.obs, "step {k}");
        assert_eq!(wire.buffers.rewards, out.rewards);
        assert_eq!(wire.buffers.truncated, out.truncated);
        assert_eq!(wire.buffers.info, out.info);
    }
    // A NaN action is refused with the env and entry named; the batch keeps serving.
    let mut bad = actions(4, 0);
    bad[5] = f32::NAN;
    let e = handler
        .handle(Endpoint::Step, &encode_step_request(handle, 4, 3, &bad).unwrap())
        .unwrap_err();
    assert!(format!("{e:?}").contains("must be finite"), "{e:?}");
    let a = actions(4, 99);
    local.step(&a, &mut out).unwrap();
    let wire = decode_reply(
        &handler
            .handle(Endpoint::Step, &encode_step_request(handle, 4, 3, &a).unwrap())
            .unwrap(),
    )
    .unwrap();
    assert_eq!(wire.buffers.obs, out.obs);
}

fn gravcomp_handler(limits: ServerLimits) -> Handler {
    Handler::new("e2e", core_factory().unwrap(), thread_pool(2).unwrap(), limits)
}

fn make(h: &Handler, num_envs: usize, config: serde_json::Value) -> Result<MakeReply, ErrorReply> {
    let req = json!({"task_id": GRAV_COMP_V0, "num_envs": num_envs, "config": config});
    h.handle(Endpoint::Make, req.to_string().as_bytes())
        .map(|b| serde_json::from_slice(&b).unwrap())
}

#[test] // substeps = 4e9 was accepted (its first step stalled the server); now refused at make, naming the field.
fn out_of_range_config_is_refused_at_make() {
    let h = gravcomp_handler(ServerLimits::default());
    for (config, field) in [
        (json!({"substeps": 4_000_000_000u32}), "substeps"),
        (
            json!({"integrator": {"newton_iterations": 100_000}}),
            "newton_iterations",
        ),
        (json!({"control_period_s": 1e-9}), "control_period_s"),
    ] {
        let e = make(&h, 1, config).unwrap_err();
        assert_eq!(e.code, ErrorCode::InvalidConfig);
        assert!(e.message.contains(field), "{}", e.message);
    }
}

#[test] // The work of one step (envs × substeps × iterations) is bounded by --max-step-work.
fn step_work_is_bounded() {
    let h = gravcomp_handler(ServerLimits {
        max_step_work: 1000,
        ..Default::default()
    });
    let e = make(
        &h,
        2,
        json!({"substeps": 500, "integrator": {"newton_iterations": 2}}),
    )
    .unwrap_err();
    assert_eq!(e.code, ErrorCode::LimitExceeded);
    assert!(
        e.message.contains("2000 units") && e.message.contains("--max-step-work"),
        "{}",
        e.message
    );
    make(
        &h,
        2,
        json!({"substeps": 250, "integrator": {"newton_iterations": 2}}),
    )
    .unwrap();
}

#[test] // An exploding env's reason reaches the client in the reply's notes, with the env index and code.
fn nonfinite_reason_is_in_the_reply() {
    let h = gravcomp_handler(ServerLimits::default());
    let m = make(&h, 2, json!({"tension_max_n": 1e5})).unwrap();
    let handle = u64::from_str_radix(&m.handle, 16).unwrap();
    let calm = json!({"reference": {"type": "step", "time_s": 0.0, "tensions_n": [2.0]}});
    let wild = json!({"reference": {"type": "step", "time_s": 0.0, "tensions_n": [5e4]}});
    let reset =
        encode_reset_request(handle, 2, &Seeds::PerEnv(vec![1, 2]), Some(&json!([calm, wild]))).unwrap();
    h.handle(Endpoint::Reset, &reset).unwrap();
    let nf = m
        .spec
        .info_slices
        .iter()
        .find(|s| s.name == "nonfinite")
        .unwrap()
        .start;
    let i = m.spec.info_size;
    for _ in 0..50 {
        let r = decode_reply(
            &h.handle(
                Endpoint::Step,
                &encode_step_request(handle, 2, 3, &[0.0; 6]).unwrap(),
            )
            .unwrap(),
        )
        .unwrap();
        if r.buffers.info[i + nf] == 1.0 {
            assert_eq!(r.notes.len(), 1, "{:?}", r.notes);
            assert_eq!((r.notes[0].env, r.notes[0].code), (1, NoteCode::Nonfinite));
            assert!(
                r.notes[0].message.starts_with("at t = "),
                "{}",
                r.notes[0].message
            );
            return;
        }
        assert!(r.notes.is_empty(), "no note before the failure: {:?}", r.notes);
    }
    panic!("the wild env never failed");
}
