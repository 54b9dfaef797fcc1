//! `serve` end to end over a real Zenoh session on a free loopback port: a client-mode session
//! lists tasks, makes a batch, resets and steps it, gets a JSON error reply for an unknown handle,
//! and the server stops cleanly when its shutdown future resolves.

use std::sync::Arc;
use std::time::{Duration, Instant};

use softrod_core::env::Seeds;
use softrod_server::config::{zenoh_config, ZenohArgs};
use softrod_server::frame;
use softrod_server::handler::{Handler, ServerLimits};
use softrod_server::keys::Endpoint;
use softrod_server::linear_env::{LinearFactory, LINEAR_TASK_ID};
use softrod_server::messages::{handle_from_hex, ErrorCode, ErrorReply, MakeReply, TasksReply};

const NAME: &str = "rust-e2e";
/// Time a just-started server may take to answer (session open plus queryable declaration).
const STARTUP_S: u64 = 20;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

async fn client(endpoint: &str) -> zenoh::Session {
    let deadline = Instant::now() + Duration::from_secs(STARTUP_S);
    loop {
        let mut c = zenoh::Config::default();
        c.insert_json5("mode", "\"client\"").unwrap();
        c.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
            .unwrap();
        c.insert_json5("scouting/multicast/enabled", "false").unwrap();
        match zenoh::open(c).await {
            Ok(s) => return s,
            Err(e) if Instant::now() > deadline => panic!("cannot connect to {endpoint}: {e}"),
            Err(_) => tokio::time::sleep(Duration::from_millis(50)).await,
        }
    }
}

/// The first reply to a query on `endpoint` (payload `body`), as Ok(bytes) or Err(error reply).
async fn ask(s: &zenoh::Session, endpoint: Endpoint, body: Vec<u8>) -> Option<Result<Vec<u8>, ErrorReply>> {
    let replies = s
        .get(endpoint.key(NAME))
        .payload(body)
        .timeout(Duration::from_secs(10))
        .await
        .unwrap();
    let reply = replies.recv_async().await.ok()?;
    Some(match reply.result() {
        Ok(sample) => Ok(sample.payload().to_bytes().into_owned()),
        Err(e) => Err(serde_json::from_slice(&e.payload().to_bytes()).unwrap()),
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serves_over_zenoh_and_stops() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let conf = zenoh_config(&ZenohArgs {
        listen: vec![endpoint.clone()],
        ..Default::default()
    })
    .unwrap();
    let pool = Arc::new(rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap());
    let handler = Arc::new(Handler::new(
        NAME,
        Box::new(LinearFactory),
        pool,
        ServerLimits::default(),
    ));
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(softrod_server::serve::serve(
        handler,
        conf,
        Duration::from_millis(100),
        async {
            let _ = stopped.await;
        },
    ));

    let s = client(&endpoint).await;
    let deadline = Instant::now() + Duration::from_secs(STARTUP_S);
    let tasks = loop {
        if let Some(r) = ask(&s, Endpoint::Tasks, Vec::new()).await {
            break r.unwrap();
        }
        assert!(Instant::now() < deadline, "no reply to tasks");
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    let tasks: TasksReply = serde_json::from_slice(&tasks).unwrap();
    assert_eq!(tasks.tasks[0].id, LINEAR_TASK_ID);

    let make = serde_json::json!({"task_id": LINEAR_TASK_ID, "num_envs": 2, "seed": 1});
    let made = ask(&s, Endpoint::Make, make.to_string().into_bytes())
        .await
        .unwrap()
        .unwrap();
    let made: MakeReply = serde_json::from_slice(&made).unwrap();
    let h = handle_from_hex(&made.handle).unwrap();
    let reset = frame::encode_reset_request(h, 2, &Seeds::None, None).unwrap();
    let r = frame::decode_reply(&ask(&s, Endpoint::Reset, reset).await.unwrap().unwrap()).unwrap();
    assert_eq!((r.handle, r.num_envs, r.obs_size), (h, 2, 4));
    // x0 drawn in ±init_range_m = 0.5 m, v0 = 0.
    assert!(
        r.buffers.obs.chunks(4).all(|o| o[0].abs() <= 0.5 && o[2] == 0.0),
        "{:?}",
        r.buffers.obs
    );
    let step = frame::encode_step_request(h, 2, 2, &[1.0, 0.0, 0.0, -1.0]).unwrap();
    let r = frame::decode_reply(&ask(&s, Endpoint::Step, step).await.unwrap().unwrap()).unwrap();
    // v' = dt · g · a = 0.05 m/s for a = 1 (the velocity slice starts at index 2).
    assert_eq!((r.buffers.obs[2], r.buffers.obs[7]), (0.05, -0.05));

    let bogus = frame::encode_step_request(h ^ 1, 2, 2, &[0.0; 4]).unwrap();
    let e = ask(&s, Endpoint::Step, bogus).await.unwrap().unwrap_err();
    assert_eq!(e.code, ErrorCode::UnknownHandle);

    s.close().await.unwrap();
    stop.send(()).unwrap();
    tokio::time::timeout(Duration::from_secs(10), server)
        .await
        .expect("server did not stop")
        .unwrap()
        .unwrap();
}

/// A client session to `endpoint` with Zenoh user/password credentials (none when `creds` is None).
async fn client_with(endpoint: &str, creds: Option<(&str, &str)>) -> zenoh::Result<zenoh::Session> {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"client\"").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
        .unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    if let Some((user, password)) = creds {
        c.insert_json5("transport/auth/usrpwd/user", &format!("\"{user}\""))
            .unwrap();
        c.insert_json5("transport/auth/usrpwd/password", &format!("\"{password}\""))
            .unwrap();
    }
    zenoh::open(c).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)] // docs/protocol.md, "Authentication": the example
                                                            // config accepts the listed user only.
async fn user_password_authentication_refuses_the_rest() {
    let dir = std::env::temp_dir().join(format!("softrod-usrpwd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let users = dir.join("users.txt");
    std::fs::write(&users, "alice:correct-horse\n").unwrap();
    let file = dir.join("server.json5");
    std::fs::write(
        &file,
        format!(
            "{{ transport: {{ auth: {{ usrpwd: {{ dictionary_file: {:?} }} }} }} }}",
            users.display().to_string()
        ),
    )
    .unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let (stop, server) = spawn_linear_server(file, &endpoint);
    let deadline = Instant::now() + Duration::from_secs(STARTUP_S);
    let s = loop {
        match client_with(&endpoint, Some(("alice", "correct-horse"))).await {
            Ok(s) => break s,
            Err(e) => assert!(Instant::now() < deadline, "alice refused: {e}"),
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert_serves_tasks(&s, deadline).await;
    // A wrong password, an unknown user and no credentials at all: no session.
    for creds in [Some(("alice", "wrong")), Some(("mallory", "correct-horse")), None] {
        assert!(
            client_with(&endpoint, creds).await.is_err(),
            "{creds:?} was let in"
        );
    }
    s.close().await.unwrap();
    stop.send(()).unwrap();
    tokio::time::timeout(Duration::from_secs(10), server)
        .await
        .expect("server did not stop")
        .unwrap()
        .unwrap();
    std::fs::remove_dir_all(&dir).ok();
}

/// Runs `openssl` with `args` in `dir` (the test's certificates are made at run time).
fn openssl(dir: &std::path::Path, args: &[&str]) {
    let out = std::process::Command::new("openssl")
        .args(args)
        .current_dir(dir)
        .output()
        .expect("openssl runs");
    assert!(
        out.status.success(),
        "openssl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A CA `<ca>.key/.pem`, and a key and certificate `<name>.key/.pem` signed by it for 127.0.0.1.
fn make_ca(dir: &std::path::Path, ca: &str) {
    let subj = format!("/CN={ca}");
    openssl(
        dir,
        &[
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-days",
            "2",
            "-subj",
            &subj,
            "-keyout",
            &format!("{ca}.key"),
            "-out",
            &format!("{ca}.pem"),
        ],
    );
}

fn make_cert(dir: &std::path::Path, ca: &str, name: &str) {
    let ext = dir.join(format!("{name}.ext"));
    std::fs::write(&ext, "basicConstraints = CA:FALSE\nkeyUsage = digitalSignature, keyEncipherment\nextendedKeyUsage = serverAuth, clientAuth\nsubjectAltName = IP:127.0.0.1, DNS:localhost\n").unwrap();
    openssl(
        dir,
        &[
            "req",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-subj",
            &format!("/CN={name}"),
            "-keyout",
            &format!("{name}.key"),
            "-out",
            &format!("{name}.csr"),
        ],
    );
    openssl(
        dir,
        &[
            "x509",
            "-req",
            "-in",
            &format!("{name}.csr"),
            "-CA",
            &format!("{ca}.pem"),
            "-CAkey",
            &format!("{ca}.key"),
            "-CAcreateserial",
            "-days",
            "2",
            "-extfile",
            &format!("{name}.ext"),
            "-out",
            &format!("{name}.pem"),
        ],
    );
}

/// A client session over TLS to `endpoint`, trusting `ca` and presenting `cert` (a key/certificate pair).
async fn tls_client(
    endpoint: &str,
    dir: &std::path::Path,
    ca: &str,
    cert: Option<&str>,
) -> zenoh::Result<zenoh::Session> {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"client\"").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
        .unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    let path = |f: String| format!("{:?}", dir.join(f).display().to_string());
    c.insert_json5(
        "transport/link/tls/root_ca_certificate",
        &path(format!("{ca}.pem")),
    )
    .unwrap();
    if let Some(name) = cert {
        c.insert_json5("transport/link/tls/enable_mtls", "true").unwrap();
        c.insert_json5(
            "transport/link/tls/connect_private_key",
            &path(format!("{name}.key")),
        )
        .unwrap();
        c.insert_json5(
            "transport/link/tls/connect_certificate",
            &path(format!("{name}.pem")),
        )
        .unwrap();
    }
    zenoh::open(c).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)] // docs/protocol.md, "TLS": the example config serves
                                                            // TLS clients with a certificate of the known CA only.
async fn mutual_tls_refuses_unknown_clients() {
    let dir = std::env::temp_dir().join(format!("softrod-tls-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    make_ca(&dir, "lab-ca");
    make_cert(&dir, "lab-ca", "server");
    make_cert(&dir, "lab-ca", "trainer");
    make_ca(&dir, "other-ca");
    make_cert(&dir, "other-ca", "stranger");
    let p = |f: &str| dir.join(f).display().to_string();
    let file = dir.join("server.json5");
    std::fs::write(
        &file,
        format!(
            "{{ transport: {{ link: {{ tls: {{ root_ca_certificate: {:?}, listen_private_key: {:?}, \
             listen_certificate: {:?}, enable_mtls: true }} }} }} }}",
            p("lab-ca.pem"),
            p("server.key"),
            p("server.pem")
        ),
    )
    .unwrap();
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let (stop, server) = spawn_linear_server(file, &endpoint);
    let deadline = Instant::now() + Duration::from_secs(STARTUP_S);
    let s = loop {
        match tls_client(&endpoint, &dir, "lab-ca", Some("trainer")).await {
            Ok(s) => break s,
            Err(e) => assert!(Instant::now() < deadline, "trainer refused: {e}"),
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert_serves_tasks(&s, deadline).await;
    // No client certificate, or one of another CA: no session. A plain TCP client cannot reach a TLS endpoint.
    assert!(
        tls_client(&endpoint, &dir, "lab-ca", None).await.is_err(),
        "a client without a certificate was let in"
    );
    assert!(
        tls_client(&endpoint, &dir, "lab-ca", Some("stranger"))
            .await
            .is_err(),
        "a certificate of another CA was let in"
    );
    let plain = endpoint.replacen("tls/", "tcp/", 1);
    assert!(
        client_with(&plain, None).await.is_err(),
        "a plain TCP client was let in"
    );
    s.close().await.unwrap();
    stop.send(()).unwrap();
    tokio::time::timeout(Duration::from_secs(10), server)
        .await
        .expect("server did not stop")
        .unwrap()
        .unwrap();
    std::fs::remove_dir_all(&dir).ok();
}

/// The test task served on `endpoint` with the Zenoh config `file` merged over the defaults; a sender that
/// stops it, and its join handle.
fn spawn_linear_server(
    file: std::path::PathBuf,
    endpoint: &str,
) -> (
    tokio::sync::oneshot::Sender<()>,
    tokio::task::JoinHandle<Result<(), String>>,
) {
    let conf = zenoh_config(&ZenohArgs {
        config: Some(file),
        listen: vec![endpoint.to_string()],
        ..Default::default()
    })
    .unwrap();
    let pool = Arc::new(rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap());
    let handler = Arc::new(Handler::new(
        NAME,
        Box::new(LinearFactory),
        pool,
        ServerLimits::default(),
    ));
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(softrod_server::serve::serve(
        handler,
        conf,
        Duration::from_millis(100),
        async {
            let _ = stopped.await;
        },
    ));
    (stop, server)
}

/// The session gets a valid `tasks` reply before `deadline`.
async fn assert_serves_tasks(s: &zenoh::Session, deadline: Instant) {
    let tasks = loop {
        if let Some(r) = ask(s, Endpoint::Tasks, Vec::new()).await {
            break r.unwrap();
        }
        assert!(Instant::now() < deadline, "no reply to tasks");
    };
    assert!(serde_json::from_slice::<TasksReply>(&tasks).is_ok());
}
