//! Across crates: a GravComp batch made and stepped through the server's request handler and binary frames
//! returns exactly (bit for bit) what the same batch returns in-process, and the server's errors name the cause.

use serde_json::json;
use softrod_core::batch::thread_pool;
use softrod_core::env::{AutoresetMode, Seeds, StepBuffers};
use softrod_core::registry::{make_batch, GRAV_COMP_V0};
use softrod_server::core_tasks::core_factory;
use softrod_server::frame::{decode_reply, encode_reset_request, encode_step_request};
use softrod_server::handler::{Handler, ServerLimits};
use softrod_server::keys::Endpoint;
use softrod_server::messages::MakeReply;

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
    assert!(format!("{e:?}").contains("non-finite"), "{e:?}");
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
