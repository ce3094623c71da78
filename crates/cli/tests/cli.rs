//! Tests of the `softtouch` binary: the MCAP log read back, interruption (SIGINT and
//! SIGKILL), bad input, `bench-touch --json`, the PNG.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use softtouch_sim::{run, ArmModel, EnvName, Method, ScenarioConfig};

const BIN: &str = env!("CARGO_BIN_EXE_softtouch");

/// The per-period topics: one message per control period each.
const TOPICS: [&str; 3] = ["/joint_states", "/record", "/force_reference"];
/// The 3D scene's topics: the URDF once, `/tf` and `/scene` at 100 Hz and where contact
/// begins or ends.
const SCENE_TOPICS: [&str; 3] = ["/robot_description", "/tf", "/scene"];

/// How many `/tf` (and `/scene`) messages the log of `records` has: every 10th period
/// (100 Hz at 1 kHz) and every period where contact begins or ends.
fn scene_count(records: &[softtouch_sim::Record]) -> usize {
    let mut last = None;
    records
        .iter()
        .enumerate()
        .filter(|(k, r)| {
            let c = r.contact_force > 0.0;
            let changed = last != Some(c);
            last = Some(c);
            k % 10 == 0 || changed
        })
        .count()
}

/// (topic, message encoding, schema name, schema encoding) of every channel, sorted.
fn channel_schemas(summary: &mcap::Summary) -> Vec<(String, String, String, String)> {
    let mut channels: Vec<_> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("every channel has a schema");
            (
                c.topic.clone(),
                c.message_encoding.clone(),
                s.name.clone(),
                s.encoding.clone(),
            )
        })
        .collect();
    channels.sort();
    channels
}

/// Message count per topic, from the summary.
fn counts_by_topic(summary: &mcap::Summary) -> BTreeMap<String, u64> {
    let stats = summary.stats.as_ref().expect("statistics");
    stats
        .channel_message_counts
        .iter()
        .map(|(id, c)| (summary.channels[id].topic.clone(), *c))
        .collect()
}

/// A fresh directory for one test.
fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("softtouch-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The `.part` files left in `dir` (and its subdirectories one level down).
fn parts_in(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(parts_in(&p));
        } else if p.to_string_lossy().ends_with(".part") {
            out.push(p);
        }
    }
    out
}

fn softtouch(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("run softtouch")
}

fn repo_file(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
        .display()
        .to_string()
}

fn metadata(buf: &[u8], summary: &mcap::Summary) -> BTreeMap<String, BTreeMap<String, String>> {
    summary
        .metadata_indexes
        .iter()
        .map(|i| {
            let m = mcap::read::metadata(buf, i).unwrap();
            (m.name, m.metadata)
        })
        .collect()
}

fn json(data: &[u8]) -> serde_json::Value {
    serde_json::from_slice(data).expect("message is JSON")
}

#[test]
fn log_reads_back_and_matches_the_run() {
    let dir = tmp("log");
    let out = dir.join("run.mcap");
    let o = softtouch(&[
        "run",
        "--env",
        "cardboard",
        "--method",
        "proposed",
        "--duration",
        "4.5",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        o.stderr.is_empty(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("peak"), "{stdout}");
    assert!(parts_in(&dir).is_empty());

    // The same run in-process.
    let mut cfg = ScenarioConfig::paper(EnvName::Cardboard, Method::Proposed);
    cfg.duration = 4.5;
    cfg.seed = 3;
    let model = ArmModel::bundled();
    let r = run(&model, &cfg).unwrap();
    let n = r.records.len();
    assert_eq!(n, 4500);

    let buf = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&buf).unwrap().expect("indexed file");
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(
        stats.channel_count as usize,
        TOPICS.len() + SCENE_TOPICS.len()
    );
    let scene = scene_count(&r.records) as u64;
    assert_eq!(
        stats.message_count,
        TOPICS.len() as u64 * n as u64 + 1 + 2 * scene
    );
    let topics: Vec<_> = channel_schemas(&summary)
        .into_iter()
        .filter(|t| TOPICS.contains(&t.0.as_str()))
        .collect();
    let mut want = TOPICS.to_vec();
    want.sort();
    assert_eq!(
        topics.iter().map(|t| t.0.as_str()).collect::<Vec<_>>(),
        want
    );
    for (topic, enc, schema, schema_enc) in &topics {
        assert_eq!(enc, "json", "{topic}");
        assert_eq!(schema_enc, "jsonschema", "{topic}");
        if topic == "/joint_states" {
            assert_eq!(schema, "foxglove.JointStates");
        } else if topic == "/record" {
            assert_eq!(schema, "softtouch.Record");
        } else {
            assert!(schema.starts_with("softtouch."), "{topic}: {schema}");
        }
    }
    // The record channel: its JSON Schema has exactly the one schema's fields, and its
    // metadata names the codes as the core does.
    let fields: Vec<&str> = softtouch_sim::schema::fields()
        .iter()
        .map(|f| f.name)
        .collect();
    let record = summary
        .channels
        .values()
        .find(|c| c.topic == "/record")
        .expect("a /record channel");
    let js: serde_json::Value =
        serde_json::from_slice(&record.schema.as_ref().unwrap().data).unwrap();
    let mut props: Vec<&str> = js["properties"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    props.sort();
    let mut sorted = fields.clone();
    sorted.sort();
    assert_eq!(props, sorted, "JSON Schema properties");
    let codes: serde_json::Value = serde_json::from_str(&record.metadata["codes"]).unwrap();
    use softtouch_core::supervisor::{HoldReason, Mode};
    for m in Mode::ALL {
        assert_eq!(codes["mode"][m.code().to_string()], m.as_str());
    }
    for h in HoldReason::ALL {
        assert_eq!(codes["hold"][h.code().to_string()], h.as_str());
    }
    assert_eq!(codes["fault"]["1"], "non_finite_input");
    for (topic, count) in counts_by_topic(&summary) {
        let want = match topic.as_str() {
            "/robot_description" => 1,
            "/tf" | "/scene" => scene,
            _ => n as u64,
        };
        assert_eq!(count, want, "{topic}");
    }

    // Metadata: the configuration and the metrics.
    let meta = metadata(&buf, &summary);
    let scenario = &meta["scenario"];
    let logged = ScenarioConfig::from_toml_str(&scenario["config"], "log").unwrap();
    assert_eq!(logged, cfg);
    assert_eq!(scenario["softtouch_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(scenario["joint_names"], "joint1,joint2,joint3");
    let result = &meta["result"];
    assert_eq!(result["interrupted"], "false");
    assert_eq!(result["steps"], n.to_string());
    let metrics: serde_json::Value = serde_json::from_str(&result["metrics"]).unwrap();
    assert_eq!(metrics, serde_json::to_value(r.metrics).unwrap());

    // Values, message by message.
    let drive = |i: usize| {
        let d = &model.joints[i].drive;
        d.torque_constant * d.gear_ratio
    };
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        if SCENE_TOPICS.contains(&m.channel.topic.as_str()) {
            continue; // log_3d_scene_matches_the_run
        }
        let k = seen.entry(m.channel.topic.clone()).or_default();
        let rec = &r.records[*k];
        assert_eq!(m.log_time, (rec.t * 1e9).round() as u64);
        assert_eq!(m.sequence as usize, *k);
        let v = json(&m.data);
        match m.channel.topic.as_str() {
            "/joint_states" => {
                assert_eq!(
                    v["timestamp"]["sec"].as_u64().unwrap(),
                    m.log_time / 1_000_000_000
                );
                assert_eq!(
                    v["timestamp"]["nsec"].as_u64().unwrap(),
                    m.log_time % 1_000_000_000
                );
                for i in 0..3 {
                    let j = &v["joints"][i];
                    assert_eq!(j["name"], format!("joint{}", i + 1));
                    assert_eq!(j["position"].as_f64().unwrap(), rec.link_angle[i]);
                    assert_eq!(j["velocity"].as_f64().unwrap(), rec.link_speed[i]);
                    assert_eq!(
                        j["effort"].as_f64().unwrap(),
                        drive(i) * rec.current_command[i]
                    );
                }
            }
            "/record" => {
                // The whole record under the schema's names, value for value.
                let mut keys: Vec<&str> =
                    v.as_object().unwrap().keys().map(String::as_str).collect();
                keys.sort();
                let mut sorted = fields.clone();
                sorted.sort();
                assert_eq!(keys, sorted);
                assert_eq!(v, serde_json::to_value(rec).unwrap());
                assert_eq!(v["time"].as_f64().unwrap(), rec.t);
                assert_eq!(
                    v["contact_torque"][2].as_f64().unwrap(),
                    rec.contact_torque[2]
                );
            }
            "/force_reference" => {
                assert_eq!(v["force_ref"].as_f64().unwrap(), cfg.force_ref);
                assert_eq!(
                    v["active"].as_bool().unwrap(),
                    rec.mode[2] == Mode::Force.code()
                );
            }
            t => panic!("unexpected topic {t}"),
        }
        *k += 1;
    }
    assert_eq!(seen.len(), TOPICS.len());
    assert!(seen.values().all(|&c| c == n));
    // The run touched and switched: the log shows force mode.
    assert!(r
        .records
        .iter()
        .any(|x| x.mode[2] == softtouch_core::supervisor::Mode::Force.code()));
    let _ = std::fs::remove_dir_all(&dir);
}

fn spawn_long(out: &Path) -> std::process::Child {
    Command::new(BIN)
        .args([
            "run",
            "--env",
            "concrete",
            "--method",
            "proposed",
            "--duration",
            "600",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn sigint_leaves_a_complete_indexed_log() {
    let dir = tmp("sigint");
    let out = dir.join("long.mcap");
    let child = spawn_long(&out);
    std::thread::sleep(Duration::from_millis(1000));
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.exists(), "renamed after SIGINT");
    assert!(parts_in(&dir).is_empty());
    let buf = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&buf)
        .unwrap()
        .expect("summary after SIGINT");
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(
        stats.channel_count as usize,
        TOPICS.len() + SCENE_TOPICS.len()
    );
    let by_topic = counts_by_topic(&summary);
    let counts: Vec<u64> = TOPICS.iter().map(|t| by_topic[*t]).collect();
    assert!(counts[0] > 100, "ran a while: {counts:?}");
    assert!(counts.iter().all(|&c| c == counts[0]), "{counts:?}");
    assert!(counts[0] < 600_000, "stopped early");
    // Seekable: every chunk index points at a readable chunk, and a full read works.
    assert_eq!(summary.chunk_indexes.len() as u32, stats.chunk_count);
    let mut indexed = 0u64;
    for ci in &summary.chunk_indexes {
        indexed += summary.stream_chunk(&buf, ci).unwrap().count() as u64;
    }
    assert_eq!(indexed, stats.message_count);
    let mut total = 0u64;
    for m in mcap::MessageStream::new(&buf).unwrap() {
        m.unwrap();
        total += 1;
    }
    assert_eq!(total, stats.message_count);
    let meta = metadata(&buf, &summary);
    assert_eq!(meta["result"]["interrupted"], "true");
    assert_eq!(meta["result"]["steps"], counts[0].to_string());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigkill_leaves_readable_flushed_chunks() {
    let dir = tmp("sigkill");
    let out = dir.join("long.mcap");
    let mut child = spawn_long(&out);
    std::thread::sleep(Duration::from_millis(1500));
    child.kill().unwrap(); // SIGKILL
    let st = child.wait().unwrap();
    assert_eq!(st.code(), None, "killed by a signal");
    assert!(!out.exists(), "no file under the requested name");
    // The unique temporary name: long.mcap.<pid>-<n>.part.
    let parts = parts_in(&dir);
    assert_eq!(parts.len(), 1, "{parts:?}");
    let part = parts[0].clone();
    let name = part.file_name().unwrap().to_string_lossy().to_string();
    assert!(
        name.starts_with(&format!("long.mcap.{}-", child.id())),
        "{name}"
    );
    let buf = std::fs::read(&part).unwrap();
    assert!(mcap::Summary::read(&buf).is_err() || mcap::Summary::read(&buf).unwrap().is_none());

    // Non-seeking: the records up to the first damaged one.
    let mut chunks = Vec::new();
    for rec in mcap::read::LinearReader::new(&buf).unwrap() {
        match rec {
            Ok(mcap::records::Record::Chunk { header, .. }) => {
                chunks.push((header.message_start_time, header.message_end_time))
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    assert!(!chunks.is_empty(), "at least one flushed chunk");
    // Each chunk covers at most the flush period (0.5 s): a kill loses less than that plus
    // the period being written.
    for (a, b) in &chunks {
        assert!(b - a < 500_000_000, "chunk spans {a}..{b} ns");
    }
    // The messages: every channel, contiguous from the start, up to the last flush.
    let mut per: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        match m {
            Ok(m) if SCENE_TOPICS.contains(&m.channel.topic.as_str()) => {}
            Ok(m) => per
                .entry(m.channel.topic.clone())
                .or_default()
                .push(m.log_time),
            Err(_) => break,
        }
    }
    assert_eq!(per.len(), TOPICS.len());
    let n = per["/joint_states"].len();
    assert!(n >= 500, "at least one flush: {n}");
    assert_eq!(n % 500, 0, "whole flush periods");
    for (topic, times) in &per {
        assert_eq!(times.len(), n, "{topic}");
        for (k, t) in times.iter().enumerate() {
            assert_eq!(*t, (k as u64 + 1) * 1_000_000, "{topic} message {k}");
        }
    }
    let last_flushed = chunks.last().unwrap().1;
    assert_eq!(last_flushed, n as u64 * 1_000_000);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Exit code 2, exactly one line on stderr starting with `error:` and containing `needle`,
/// and nothing left under `out` (nor `out.part`).
fn assert_bad(args: &[&str], needle: &str, out: &Path) {
    let o = softtouch(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: one line: {err:?}");
    assert!(err.ends_with('\n'));
    assert!(err.starts_with("error: "), "{err}");
    assert!(
        err.contains(needle),
        "{args:?}: {err:?} should name {needle:?}"
    );
    assert!(!err.contains("panicked"), "{err}");
    // The bad-input table of docs/bad-input.md:
    // `cargo test --release -p softtouch-cli --test cli bad_input -- --nocapture --test-threads 1`.
    // Paths are shown relative to the test's directory and to the repository.
    let _ = out;
    let strip = |t: &str| {
        let prefix = format!(
            "{}/softtouch-cli-{}-",
            std::env::temp_dir().display(),
            std::process::id()
        );
        let mut t = t.replace(&repo_file(""), "");
        while let Some(i) = t.find(&prefix) {
            let rest = &t[i + prefix.len()..];
            let j = rest.find('/').map_or(rest.len(), |j| j + 1);
            t = format!("{}{}", &t[..i], &rest[j..]);
        }
        t
    };
    // Backticks in a message (toml's field names) as quotes, to keep the table's cells.
    println!(
        "| `softtouch {}` | {} |",
        strip(&args.join(" ")),
        strip(err.trim()).replace('`', "'").replace('|', "\\|")
    );
    assert!(!out.exists(), "{args:?}: left {}", out.display());
    if let Some(d) = out.parent() {
        assert!(parts_in(d).is_empty(), "{args:?}: left a .part");
    }
}

/// As [`assert_bad`] for outputs that exist before the command (inputs, FIFOs, devices):
/// each of `keep` is unchanged afterwards (same length and modification time), and no
/// `.part` is left in `dir`.
fn assert_bad_keeps(args: &[&str], needle: &str, dir: &Path, keep: &[&Path]) {
    let before: Vec<_> = keep
        .iter()
        .map(|p| {
            std::fs::symlink_metadata(p)
                .map(|m| (m.len(), m.modified().ok(), m.file_type()))
                .ok()
        })
        .collect();
    let absent = dir.join("absent.mcap");
    assert_bad(args, needle, &absent);
    for (p, b) in keep.iter().zip(before) {
        let now = std::fs::symlink_metadata(p)
            .map(|m| (m.len(), m.modified().ok(), m.file_type()))
            .ok();
        assert_eq!(now, b, "{args:?}: {} changed", p.display());
    }
    assert!(parts_in(dir).is_empty(), "{args:?}: left a .part");
}

#[test]
fn bad_input_outputs_are_refused_and_nothing_is_replaced() {
    let dir = tmp("badout");
    let d = |n: &str| dir.join(n).display().to_string();
    let x = d("x.mcap");
    // --out equal to --plot: the log would be overwritten by the figure.
    assert_bad(
        &["run", "--duration", "0.1", "--out", &x, "--plot", &x],
        "same file",
        Path::new(&x),
    );
    // --plot naming the log by another path.
    let alias = format!("{}/./x.mcap", dir.display());
    assert_bad(
        &["run", "--duration", "0.1", "--out", &x, "--plot", &alias],
        "same file",
        Path::new(&x),
    );
    let xpng = d("x.png");
    // The same file by another path.
    let xpng_alias = format!("{}/./x.png", dir.display());
    assert_bad(
        &[
            "run",
            "--duration",
            "0.1",
            "--out",
            &xpng,
            "--plot",
            &xpng_alias,
        ],
        "same file",
        Path::new(&xpng),
    );
    // Not a PNG name.
    assert_bad(
        &[
            "run",
            "--duration",
            "0.1",
            "--out",
            &x,
            "--plot",
            &d("x.svg"),
        ],
        "--plot",
        Path::new(&x),
    );
    // --out onto an input: the config, the URDF, the drive file.
    let cfg = d("in.toml");
    std::fs::write(&cfg, "duration = 0.1\n").unwrap();
    assert_bad_keeps(
        &["run", "--config", &cfg, "--out", &cfg],
        "same file as --config",
        &dir,
        &[Path::new(&cfg)],
    );
    let urdf = d("arm.urdf");
    let drive = d("arm.drive.toml");
    std::fs::copy(repo_file("urdf/arm3.urdf"), &urdf).unwrap();
    std::fs::copy(repo_file("urdf/arm3.drive.toml"), &drive).unwrap();
    assert_bad_keeps(
        &[
            "run",
            "--duration",
            "0.1",
            "--urdf",
            &urdf,
            "--drive",
            &drive,
            "--out",
            &urdf,
        ],
        "same file as --urdf",
        &dir,
        &[Path::new(&urdf)],
    );
    assert_bad_keeps(
        &[
            "run",
            "--duration",
            "0.1",
            "--urdf",
            &urdf,
            "--drive",
            &drive,
            "--out",
            &x,
            "--plot",
            &drive,
        ],
        "--plot",
        &dir,
        &[Path::new(&drive)],
    );
    // Not regular files: a FIFO (would block or be replaced), a device, a symbolic link.
    let fifo = d("fifo.mcap");
    let st = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(st.success());
    assert_bad_keeps(
        &["run", "--duration", "0.1", "--out", &fifo],
        "not a regular file (a FIFO)",
        &dir,
        &[Path::new(&fifo)],
    );
    assert_bad_keeps(
        &["run", "--duration", "0.1", "--out", "/dev/null"],
        "not a regular file (a device)",
        &dir,
        &[Path::new("/dev/null")],
    );
    let link = d("link.mcap");
    std::os::unix::fs::symlink(&cfg, &link).unwrap();
    assert_bad_keeps(
        &["run", "--duration", "0.1", "--out", &link],
        "a symbolic link",
        &dir,
        &[Path::new(&link), Path::new(&cfg)],
    );
    assert_bad(
        &[
            "bench-touch",
            "--grid",
            "--duration",
            "0.1",
            "--heatmap",
            &d("grid.jpg"),
        ],
        "--heatmap",
        Path::new(&d("grid.jpg")),
    );
    // demo: an output that is a directory is refused before anything runs.
    let demo = dir.join("demo");
    std::fs::create_dir_all(demo.join("styrofoam.png")).unwrap();
    assert_bad(
        &["demo", "--out", demo.to_str().unwrap()],
        "styrofoam.png: is a directory",
        &demo.join("concrete_hybrid.mcap"),
    );
    assert_eq!(
        std::fs::read_dir(&demo).unwrap().count(),
        1,
        "nothing written"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_is_one_line_and_exit_2() {
    let dir = tmp("bad");
    let out = dir.join("x.mcap");
    let o = out.to_str().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    assert_bad(
        &["run", "--env", "mud", "--method", "hybrid", "--out", o],
        "\"mud\"",
        &out,
    );
    assert_bad(
        &["run", "--env", "concrete", "--method", "slow", "--out", o],
        "\"slow\"",
        &out,
    );
    let malformed = write("malformed.toml", "env = \"concrete\"\nduration = = 3\n");
    assert_bad(
        &["run", "--config", &malformed, "--out", o],
        "malformed.toml: line 2",
        &out,
    );
    let wrong_type = write("wrong_type.toml", "seed = \"zero\"\n");
    assert_bad(
        &["run", "--config", &wrong_type, "--out", o],
        "wrong_type.toml",
        &out,
    );
    let unknown = write("unknown.toml", "durration = 3\n");
    assert_bad(
        &["run", "--config", &unknown, "--out", o],
        "durration",
        &out,
    );
    let range = write("range.toml", "duration = -1.0\n");
    assert_bad(&["run", "--config", &range, "--out", o], "duration", &out);
    let range2 = write("range2.toml", "[controller.force]\nk_fs2 = 0.0\n");
    assert_bad(
        &["run", "--config", &range2, "--out", o],
        "controller.force.k_fs2",
        &out,
    );
    assert_bad(&["run", "--duration", "-3", "--out", o], "--duration", &out);
    let fast_loop = write("fast_loop.toml", "[controller]\nspeed_bandwidth = 150.0\n");
    assert_bad(
        &["run", "--config", &fast_loop, "--out", o],
        "accepted up to 120 rad/s",
        &out,
    );
    let unsafe_approach = write(
        "unsafe_approach.toml",
        "approach_speed = -1.0\n[controller.limits]\ntransient_torque = [150.0, 150.0, 150.0]\n",
    );
    assert_bad(
        &["run", "--config", &unsafe_approach, "--out", o],
        "at most",
        &out,
    );
    let drive = repo_file("urdf/arm3.drive.toml");
    let missing = dir.join("missing.urdf").display().to_string();
    assert_bad(
        &["run", "--urdf", &missing, "--drive", &drive, "--out", o],
        "missing.urdf",
        &out,
    );
    let broken = write("broken.urdf", "<robot name=\"x\"><link name=\"a\">");
    assert_bad(
        &["run", "--urdf", &broken, "--drive", &drive, "--out", o],
        "broken.urdf",
        &out,
    );
    let no_dir = dir.join("no/such/dir/x.mcap");
    assert_bad(
        &[
            "run",
            "--duration",
            "0.1",
            "--out",
            no_dir.to_str().unwrap(),
        ],
        "no/such/dir/x.mcap",
        &no_dir,
    );
    // An output that is a directory.
    let as_dir = dir.join("isdir.mcap");
    std::fs::create_dir_all(&as_dir).unwrap();
    let o2 = softtouch(&[
        "run",
        "--duration",
        "0.1",
        "--out",
        as_dir.to_str().unwrap(),
    ]);
    assert_eq!(o2.status.code(), Some(2));
    assert_eq!(String::from_utf8_lossy(&o2.stderr).lines().count(), 1);
    // Unwritable plot path: no log left either.
    let png = dir.join("no/such/dir/x.png");
    assert_bad(
        &[
            "run",
            "--duration",
            "0.1",
            "--out",
            o,
            "--plot",
            png.to_str().unwrap(),
        ],
        "x.png",
        &png,
    );
    assert!(!out.exists());
    assert_bad(&["bench-touch", "--envs", "concrete,mud"], "\"mud\"", &out);
    assert_bad(&["bench-touch", "--methods", "fast"], "\"fast\"", &out);
    for bad in ["-1e3", "stiff"] {
        assert_bad(
            &["bench-touch", "--grid", "--stiffness", bad],
            "--stiffness",
            &out,
        );
    }
    assert_bad(
        &["bench-touch", "--grid", "--speeds", "0"],
        "--speeds",
        &out,
    );
    let no_gain = write(
        "no_gain.toml",
        "[controller]\nestimator = \"momentum\"\nmomentum_bandwidth = 0.0\n",
    );
    assert_bad(
        &["run", "--config", &no_gain, "--out", o],
        "controller.momentum_bandwidth",
        &out,
    );
    let kalman = write("kalman.toml", "[controller]\nestimator = \"kalman\"\n");
    assert_bad(
        &["run", "--config", &kalman, "--out", o],
        "`reaction` or `momentum`",
        &out,
    );
    assert_bad(
        &["bench-touch", "--observers", "--momentum-bandwidth", "0"],
        "--momentum-bandwidth",
        &out,
    );
    assert_bad(
        &["bench-touch", "--observers", "--friction-comp", "tanh"],
        "--friction-comp: unknown choice \"tanh\"",
        &out,
    );
    assert_bad(
        &[
            "bench-touch",
            "--model-error",
            "mass=1.3",
            "--online-bias",
            "maybe",
        ],
        "--online-bias: unknown choice \"maybe\"",
        &out,
    );
    assert_bad(
        &["bench-touch", "--online-bias", "on"],
        "--online-bias is for --model-error",
        &out,
    );
    let band = write(
        "band.toml",
        "[controller]\nfriction_compensation = \"stiction_band\"\nfriction_band = -1.0\n",
    );
    assert_bad(
        &["run", "--config", &band, "--out", o],
        "controller.friction_band",
        &out,
    );
    let bias = write(
        "bias.toml",
        "[controller.online_bias]\nenabled = true\ntime_constant = 0.0\n",
    );
    assert_bad(
        &["run", "--config", &bias, "--out", o],
        "controller.online_bias.time_constant",
        &out,
    );
    let gradient = write(
        "gradient.toml",
        "[controller.online_bias]\nenabled = true\npose_gradient = -1.0\n",
    );
    assert_bad(
        &["run", "--config", &gradient, "--out", o],
        "controller.online_bias.pose_gradient",
        &out,
    );
    // Configs that used to abort (a 126 GB allocation) or run for hours.
    let huge = write(
        "huge.toml",
        "control_dt = 1e-5\nphysics_dt = 1e-5\nduration = 3600.0\n",
    );
    assert_bad(&["run", "--config", &huge, "--out", o], "control_dt", &out);
    let fine = write("fine.toml", "physics_dt = 1e-12\n");
    assert_bad(&["run", "--config", &fine, "--out", o], "physics_dt", &out);
    // A URDF whose joints form a cycle.
    let cycle = write(
        "cycle.urdf",
        &std::fs::read_to_string(repo_file("urdf/arm3.urdf")).unwrap().replace(
            "</robot>",
            "<joint name=\"closing\" type=\"fixed\"><parent link=\"tool_tip\"/><child link=\"turret\"/></joint></robot>",
        ),
    );
    assert_bad(
        &["run", "--urdf", &cycle, "--drive", &drive, "--out", o],
        "joint \"closing\"",
        &out,
    );
    // Usage errors (clap) are one line too.
    assert_bad(&["run", "--env", "concrete"], "--out", &out);
    assert_bad(&["run", "--duration", "abc", "--out", o], "abc", &out);
    assert_bad(&["run", "--log-format", "xml", "--out", o], "'xml'", &out);
    assert_bad(&["frobnicate"], "frobnicate", &out);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--log-format ros2`: profile `ros2`, only CDR channels with `ros2msg` schemas (a bag
/// for `ros2 bag play`), each message behind the CDR_LE header, the same metadata records.
/// The values are checked against the JSON log in `tests/python/test_cli_ros2.py`.
#[test]
fn ros2_log_is_a_cdr_bag() {
    let dir = tmp("ros2");
    let out = dir.join("bag.mcap");
    let o = softtouch(&[
        "run",
        "--duration",
        "0.3",
        "--log-format",
        "ros2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let buf = std::fs::read(&out).unwrap();
    let profile = mcap::read::LinearReader::new(&buf)
        .unwrap()
        .find_map(|r| match r {
            Ok(mcap::records::Record::Header(h)) => Some(h.profile),
            _ => None,
        });
    assert_eq!(profile.as_deref(), Some("ros2"));
    let summary = mcap::Summary::read(&buf).unwrap().expect("indexed file");
    let channels = channel_schemas(&summary);
    let t = |topic: &str, ty: &str| {
        (
            topic.to_string(),
            "cdr".to_string(),
            ty.to_string(),
            "ros2msg".to_string(),
        )
    };
    assert_eq!(
        channels,
        [
            t("/joint_states", "sensor_msgs/msg/JointState"),
            t("/mode", "std_msgs/msg/UInt8MultiArray"),
            t("/wrench/estimate", "geometry_msgs/msg/WrenchStamped"),
            t("/wrench/true", "geometry_msgs/msg/WrenchStamped"),
        ]
    );
    assert_eq!(summary.stats.as_ref().unwrap().message_count, 4 * 300);
    for m in mcap::MessageStream::new(&buf).unwrap() {
        assert_eq!(m.unwrap().data[..4], [0, 1, 0, 0]);
    }
    let meta = metadata(&buf, &summary);
    assert_eq!(meta.keys().collect::<Vec<_>>(), ["result", "scenario"]);
    assert_eq!(meta["scenario"]["joint_names"], "joint1,joint2,joint3");
    assert_eq!(meta["result"]["steps"], "300");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_touch_json_has_the_keys() {
    let o = softtouch(&[
        "bench-touch",
        "--envs",
        "styrofoam",
        "--methods",
        "hybrid,proposed",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    let keys = [
        "env",
        "method",
        "first_contact_s",
        "switch_s",
        "peak_ratio",
        "floor_ratio",
        "separations",
        "separated_s",
        "separations_after_switch",
        "zero_force_s",
        "settle_s",
        "steady_err_ratio",
        "ripple_ratio",
        "est_rms_contact_ratio",
        "est_rms_steady_ratio",
    ];
    for (row, method) in rows.iter().zip(["hybrid", "proposed"]) {
        let obj = row.as_object().unwrap();
        let mut got: Vec<&str> = obj.keys().map(|k| k.as_str()).collect();
        got.sort();
        let mut want = keys.to_vec();
        want.sort();
        assert_eq!(got, want);
        assert_eq!(row["env"], "styrofoam");
        assert_eq!(row["method"], method);
        assert!(row["peak_ratio"].as_f64().unwrap() > 0.0);
        assert!(row["separations"].is_u64());
        assert!(row["separations_after_switch"].is_u64());
    }
    // Free space: undefined metrics are null.
    let o = softtouch(&[
        "bench-touch",
        "--envs",
        "none",
        "--methods",
        "hybrid",
        "--json",
    ]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v[0]["peak_ratio"].is_null());
    assert!(v[0]["floor_ratio"].is_null());
    // The table is the default.
    let o = softtouch(&[
        "bench-touch",
        "--envs",
        "cardboard",
        "--methods",
        "proposed",
    ]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.lines().next().unwrap().starts_with("env"), "{s}");
    assert!(s.contains("cardboard  proposed"), "{s}");
}

#[test]
fn plot_is_a_valid_png() {
    let dir = tmp("png");
    let out = dir.join("r.mcap");
    let png = dir.join("r.png");
    let o = softtouch(&[
        "run",
        "--env",
        "styrofoam",
        "--method",
        "hybrid",
        "--duration",
        "4",
        "--out",
        out.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert!(
        (600..=4000).contains(&w) && (600..=4000).contains(&h),
        "{w}x{h}"
    );
    assert!(bytes.len() > 20_000, "not blank: {} bytes", bytes.len());
    assert!(parts_in(&dir).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn print_config_round_trips_and_help_works() {
    let o = softtouch(&[
        "run",
        "--env",
        "styrofoam",
        "--duration",
        "3",
        "--print-config",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cfg = ScenarioConfig::from_toml_str(&String::from_utf8_lossy(&o.stdout), "out").unwrap();
    assert_eq!(cfg.env, EnvName::Styrofoam);
    assert_eq!(cfg.duration, 3.0);
    // The printed [controller] table is complete and gives the controller the defaults give.
    assert!(cfg.controller.contains_key("limits") && cfg.controller.contains_key("drives"));
    let model = softtouch_sim::ArmModel::bundled();
    let defaults = ScenarioConfig {
        env: EnvName::Styrofoam,
        duration: 3.0,
        ..ScenarioConfig::default()
    };
    assert_eq!(
        cfg.controller_config(&model).unwrap(),
        defaults.controller_config(&model).unwrap()
    );
    for cmd in [
        vec!["--help"],
        vec!["demo", "--help"],
        vec!["run", "--help"],
        vec!["bench-touch", "--help"],
    ] {
        let o = softtouch(&cmd);
        assert!(o.status.success(), "{cmd:?}");
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("Usage"),
            "{cmd:?}"
        );
    }
}

#[test]
fn bench_touch_grid_judges_each_cell() {
    let dir = tmp("grid");
    let png = dir.join("grid.png");
    let base = [
        "bench-touch",
        "--grid",
        "--stiffness",
        "1e4",
        "--speeds",
        "0.5",
        "--methods",
        "proposed",
        "--duration",
        "2",
    ];
    let mut args = base.to_vec();
    args.extend(["--heatmap", png.to_str().unwrap()]);
    let o = softtouch(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.lines().next().unwrap().trim_start().starts_with("K_en"),
        "{s}"
    );
    let row = s
        .lines()
        .find(|l| l.contains("proposed") && l.trim_start().starts_with("1e4"))
        .unwrap_or_else(|| panic!("{s}"));
    assert_eq!(
        row.matches("PASS").count() + row.matches("FAIL").count(),
        4,
        "{row}"
    );
    assert!(s.contains("proposed: "), "{s}");
    assert!(s.contains("/1 cells pass all criteria"), "{s}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(bytes.len() > 10_000, "not blank: {} bytes", bytes.len());
    assert!(parts_in(&dir).is_empty());
    // JSON: every cell with its metrics and flags.
    let mut args = base.to_vec();
    args.push("--json");
    let o = softtouch(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let cells = v.as_array().unwrap();
    assert_eq!(cells.len(), 1);
    let c = &cells[0];
    assert_eq!(c["k_en"], 1e4);
    assert_eq!(c["speed"], 0.5);
    assert_eq!(c["method"], "proposed");
    for k in [
        "pass_settle",
        "pass_separations",
        "pass_peak",
        "pass_steady",
        "pass_all",
    ] {
        assert!(c[k].is_boolean(), "{k}: {c}");
    }
    let all = [
        "pass_settle",
        "pass_separations",
        "pass_peak",
        "pass_steady",
    ]
    .iter()
    .all(|k| c[k].as_bool().unwrap());
    assert_eq!(c["pass_all"].as_bool().unwrap(), all);
    let peak = c["peak_ratio"].as_f64().unwrap();
    let floor = c["floor_ratio"].as_f64().unwrap();
    let ratio = c["peak_over_floor"].as_f64().unwrap();
    assert!((ratio - peak / floor.max(1.0)).abs() < 1e-12);
    assert_eq!(c["pass_peak"].as_bool().unwrap(), ratio <= 1.10);
    assert!(c["first_contact_s"].as_f64().unwrap() > 0.0);
    assert!(c["separations_after_switch"].is_u64());
    // Bad stiffness values: exit 2, one line on stderr, nothing on stdout.
    for bad in ["-1e3", "nan", "stiff", "1e3,0", "inf"] {
        let o = softtouch(&[
            "bench-touch",
            "--grid",
            "--stiffness",
            bad,
            "--duration",
            "1",
        ]);
        assert_eq!(o.status.code(), Some(2), "{bad}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{bad}: {err}");
        assert!(err.starts_with("error: --stiffness"), "{bad}: {err}");
        assert!(o.stdout.is_empty(), "{bad}");
    }
    let o = softtouch(&["bench-touch", "--grid", "--speeds", "0", "--duration", "1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).starts_with("error: --speeds"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Reads `path` as a complete, indexed MCAP log; returns its message count and the
/// `result` metadata.
fn complete_log(path: &Path) -> (u64, BTreeMap<String, String>) {
    let buf = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&buf)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .unwrap_or_else(|| panic!("{}: no summary", path.display()));
    let mut n = 0;
    for m in mcap::MessageStream::new(&buf).unwrap() {
        m.unwrap();
        n += 1;
    }
    assert_eq!(n, summary.stats.as_ref().unwrap().message_count);
    let meta = metadata(&buf, &summary);
    (n, meta["result"].clone())
}

#[test]
fn two_runs_into_the_same_out_both_finish_a_complete_log() {
    let dir = tmp("race");
    let out = dir.join("same.mcap");
    let o = out.to_str().unwrap();
    let spawn = |seed: &str| {
        Command::new(BIN)
            .args(["run", "--duration", "3", "--seed", seed, "--out", o])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    for _ in 0..3 {
        let (a, b) = (spawn("1"), spawn("2"));
        for c in [a, b] {
            let r = c.wait_with_output().unwrap();
            assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        }
        let (n, result) = complete_log(&out);
        let per_period = n - 1 - 2 * 300; // the URDF, /tf and /scene at 100 Hz (no contact)
        assert_eq!(per_period, TOPICS.len() as u64 * 3000);
        assert_eq!(result["interrupted"], "false");
        assert!(parts_in(&dir).is_empty());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn sigint(pid: u32) {
    let st = Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

/// Waits for `child` with a deadline; returns its exit status and the wall time from
/// `since`.
fn wait_within(
    child: &mut std::process::Child,
    since: std::time::Instant,
    limit: Duration,
) -> (std::process::ExitStatus, Duration) {
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return (st, since.elapsed());
        }
        if since.elapsed() > limit {
            let _ = child.kill();
            panic!("did not stop within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn sigint_stops_within_half_a_second_whatever_the_config() {
    // The slowest control period the config accepts: 10,000 physics steps of 1e-7 s.
    let dir = tmp("sigint-fast");
    let cfg = dir.join("fine.toml");
    std::fs::write(&cfg, "physics_dt = 1e-7\nduration = 3600.0\n").unwrap();
    let out = dir.join("fine.mcap");
    let mut child = Command::new(BIN)
        .args([
            "run",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let t = std::time::Instant::now();
    sigint(child.id());
    // The target is 0.5 s; the assertion allows 2 s on a loaded CI machine.
    let (st, took) = wait_within(&mut child, t, Duration::from_secs(10));
    println!(
        "SIGINT to exit with physics_dt = 1e-7: {:.3} s",
        took.as_secs_f64()
    );
    assert_eq!(st.code(), Some(130));
    assert!(took < Duration::from_secs(2), "{took:?}");
    let (n, result) = complete_log(&out);
    // Every control period written is whole: one message on each of TOPICS (the scene's
    // channels are at 100 Hz, so the total alone says nothing).
    let buf = std::fs::read(&out).unwrap();
    let per_topic = counts_by_topic(&mcap::Summary::read(&buf).unwrap().expect("indexed file"));
    let periods = per_topic[TOPICS[0]];
    assert!(n > 0 && periods > 0, "{n}: {per_topic:?}");
    for topic in TOPICS {
        assert_eq!(per_topic[topic], periods, "{topic}: {per_topic:?}");
    }
    assert_eq!(result["interrupted"], "true");
    assert!(parts_in(&dir).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigint_during_demo_writes_no_log_for_runs_that_never_started() {
    let dir = tmp("demo-int");
    let out = dir.join("out");
    let mut child = Command::new(BIN)
        .args(["demo", "--out", out.to_str().unwrap()])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Early in the first runs (6 runs of about 0.15 s each on at most a few cores).
    std::thread::sleep(Duration::from_millis(60));
    let t = std::time::Instant::now();
    sigint(child.id());
    let (st, took) = wait_within(&mut child, t, Duration::from_secs(10));
    println!("demo: SIGINT to exit {:.3} s", took.as_secs_f64());
    assert!(took < Duration::from_secs(2), "{took:?}");
    let mut logs = Vec::new();
    if out.exists() {
        for e in std::fs::read_dir(&out).unwrap().flatten() {
            logs.push(e.path());
        }
    }
    assert!(parts_in(&dir).is_empty(), "{logs:?}");
    println!("demo: {} logs after SIGINT: {logs:?}", logs.len());
    if st.code() == Some(0) {
        // The machine finished all six runs within 60 ms: nothing to check.
        return;
    }
    assert_eq!(st.code(), Some(130));
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert!(logs.len() <= workers.min(6), "{logs:?}");
    for p in &logs {
        assert_eq!(
            p.extension().unwrap(),
            "mcap",
            "no figure after SIGINT: {p:?}"
        );
        let (n, result) = complete_log(p);
        assert!(n > 0, "{p:?}: a log with no message");
        assert_eq!(result["interrupted"], "true", "{p:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn demo_failing_mid_run_leaves_nothing() {
    // A file size limit of 100 KiB (SIGXFSZ ignored, so writes fail with EFBIG): every
    // log fails at its first flush, after runs have started.
    let dir = tmp("demo-fail");
    let out = dir.join("out");
    let o = Command::new("sh")
        .args([
            "-c",
            &format!(
                "trap '' XFSZ; ulimit -f 200; exec {BIN} demo --out {}",
                out.display()
            ),
        ])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("cannot write") && err.contains("File too large"),
        "{err}"
    );
    let left: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert!(left.is_empty(), "left {left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Peak resident memory (VmHWM, kB) of a `softtouch run --duration D` to the end, read
/// from /proc while it runs (`None` without /proc).
fn peak_rss_kb(dir: &Path, duration: &str) -> Option<u64> {
    let out = dir.join(format!("rss-{duration}.mcap"));
    let mut child = Command::new(BIN)
        .args([
            "run",
            "--duration",
            duration,
            "--out",
            out.to_str().unwrap(),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let status = format!("/proc/{}/status", child.id());
    let mut peak = None;
    loop {
        if let Ok(text) = std::fs::read_to_string(&status) {
            if let Some(kb) = text
                .lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse::<u64>().ok())
            {
                peak = Some(kb);
            }
        }
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    peak
}

#[test]
fn run_memory_does_not_grow_with_the_duration() {
    let dir = tmp("rss");
    let (Some(short), Some(long)) = (peak_rss_kb(&dir, "5"), peak_rss_kb(&dir, "200")) else {
        eprintln!("no /proc: skipped");
        return;
    };
    println!("peak RSS: 5 s run {short} kB, 200 s run {long} kB");
    // Keeping every record would add 195,000 x ~350 B = 68 MB.
    assert!(long < short + 10_000, "5 s: {short} kB, 200 s: {long} kB");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The column table of `/record` (and of the Python result) in crates/cli/README.md is the
/// one schema's, row for row (regenerate it from the panic message after a Record change).
#[test]
fn readme_lists_the_schema_columns() {
    use softtouch_sim::schema::{self, Shape};
    let mut table = String::from("| field | shape | unit | description |\n|---|---|---|---|\n");
    for f in schema::fields() {
        let shape = match f.shape {
            Shape::PerJoint => "per joint",
            Shape::Scalar => "scalar",
        };
        let mut desc = f.description.to_string();
        if let Some(c) = f.codes {
            desc = format!("{desc}: {}", c.summary());
        }
        table.push_str(&format!(
            "| `{}` | {shape} ({}) | {} | {desc} |\n",
            f.name,
            f.dtype.numpy(),
            if f.unit.is_empty() { "-" } else { f.unit },
        ));
    }
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    assert!(
        readme.contains(&table),
        "crates/cli/README.md lacks the schema's table:\n{table}"
    );
}

/// `softtouch identify` writes a model file that `run --model` and `bench-touch --model`
/// load; the model-error section shows the error before identification and not after.
#[test]
fn identify_writes_a_model_that_run_and_bench_load() {
    let dir = tmp("identify");
    let model = dir.join("arm.toml");
    let m = model.to_str().unwrap();
    let o = softtouch(&[
        "identify",
        "--mode",
        "payload",
        "--model-error",
        "payload=2",
        "--out",
        m,
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("payload: 2.00"), "{text}");
    assert!(parts_in(&dir).is_empty());
    let id = softtouch_sim::identify::Identified::load(&model).unwrap();
    let p = id.payload.unwrap();
    assert!((p.mass - 2.0).abs() < 0.06, "{}", p.mass);
    let log = dir.join("x.mcap");
    let o = softtouch(&[
        "run",
        "--model",
        m,
        "--model-error",
        "payload=2",
        "--duration",
        "0.5",
        "--out",
        log.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = softtouch(&[
        "bench-touch",
        "--model",
        m,
        "--envs",
        "concrete",
        "--methods",
        "proposed",
        "--duration",
        "0.5",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The model-error section, 5 s (contact at 3.4 s).
    let o = softtouch(&[
        "bench-touch",
        "--model-error",
        "mass=1.3",
        "--envs",
        "concrete",
        "--duration",
        "5",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = json(&o.stdout);
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 4, "{rows:?}");
    let bias = |case: &str, model: &str| {
        rows.iter()
            .find(|r| r["model_error"] == case && r["model"] == model)
            .unwrap()["est_bias_ratio"]
            .as_f64()
            .unwrap()
    };
    assert!(bias("nominal", "urdf").abs() < 0.02);
    assert!(bias("mass=1.3", "urdf") < -0.25);
    assert!(bias("mass=1.3", "identified (links)").abs() < 0.02);
}

#[test]
fn identify_and_model_bad_input_is_one_line_and_exit_2() {
    let dir = tmp("identify-bad");
    let out = dir.join("m.toml");
    let o = out.to_str().unwrap();
    assert_bad(
        &["identify", "--mode", "joints", "--out", o],
        "\"joints\"",
        &out,
    );
    assert_bad(
        &["identify", "--amplitude", "0.5,0.6", "--out", o],
        "--amplitude: expected 3 values",
        &out,
    );
    assert_bad(
        &["identify", "--amplitude", "0.5,2,0.8", "--out", o],
        "excitation (joint2)",
        &out,
    );
    assert_bad(
        &["identify", "--amplitude", "0.5,0.6,0", "--out", o],
        "joint3 friction: not identifiable",
        &out,
    );
    assert_bad(
        &["identify", "--model-error", "mass=0", "--out", o],
        "--model-error: mass must be in (0, 10]",
        &out,
    );
    assert_bad(
        &["identify", "--model-error", "weight=1", "--out", o],
        "unknown key \"weight\"",
        &out,
    );
    assert_bad(
        &["identify", "--duration", "-1", "--out", o],
        "excitation.duration",
        &out,
    );
    let log = dir.join("x.mcap");
    let l = log.to_str().unwrap();
    assert_bad(
        &["run", "--model-error", "payload=abc", "--out", l],
        "--model-error: payload: \"abc\" is not a number",
        &log,
    );
    assert_bad(
        &["run", "--model", "/nonexistent/m.toml", "--out", l],
        "cannot read /nonexistent/m.toml",
        &log,
    );
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "format = \"other\"\n").unwrap();
    assert_bad(
        &["run", "--model", bad.to_str().unwrap(), "--out", l],
        "bad.toml: identified model: not a model file of softtouch identify: missing field",
        &log,
    );
    assert_bad(
        &["bench-touch", "--model-error", "mass=1.3", "--grid"],
        "cannot be used with",
        &log,
    );
}

/// The 3D scene of a log: every channel's schema and encoding, the URDF (topic and
/// attachment) with visuals on every link, `/tf` posing the tool tip where the simulator had
/// it, `/scene` with the plate red exactly in contact and the force arrow as long as the
/// force.
#[test]
fn log_3d_scene_matches_the_run() {
    use foxglove::messages::{FrameTransforms, SceneUpdate};
    use foxglove::Decode;
    use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

    let dir = tmp("scene");
    let out = dir.join("run.mcap");
    let o = softtouch(&[
        "run",
        "--env",
        "concrete",
        "--method",
        "proposed",
        "--duration",
        "4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut cfg = ScenarioConfig::paper(EnvName::Concrete, Method::Proposed);
    cfg.duration = 4.0;
    let model = ArmModel::bundled();
    let r = run(&model, &cfg).unwrap();

    let buf = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&buf).unwrap().expect("indexed file");
    let channels = channel_schemas(&summary);
    let want = [
        (
            "/force_reference",
            "json",
            "softtouch.ForceReference",
            "jsonschema",
        ),
        (
            "/joint_states",
            "json",
            "foxglove.JointStates",
            "jsonschema",
        ),
        ("/record", "json", "softtouch.Record", "jsonschema"),
        (
            "/robot_description",
            "json",
            "std_msgs/msg/String",
            "jsonschema",
        ),
        ("/scene", "protobuf", "foxglove.SceneUpdate", "protobuf"),
        ("/tf", "protobuf", "foxglove.FrameTransforms", "protobuf"),
    ];
    let got: Vec<(&str, &str, &str, &str)> = channels
        .iter()
        .map(|(a, b, c, d)| (a.as_str(), b.as_str(), c.as_str(), d.as_str()))
        .collect();
    assert_eq!(got, want);

    // The URDF: the attachment and the one /robot_description message, both the bundled
    // file, with a visual on every link.
    assert_eq!(summary.attachment_indexes.len(), 1);
    let att = mcap::read::attachment(&buf, &summary.attachment_indexes[0]).unwrap();
    assert_eq!(att.name, "robot_description.urdf");
    let urdf = std::str::from_utf8(&att.data).unwrap().to_string();
    assert_eq!(urdf, softtouch_sim::model::BUNDLED_URDF);
    let robot = urdf_rs::read_from_string(&urdf).unwrap();
    assert_eq!(robot.links.len(), 6);
    for l in &robot.links {
        assert!(!l.visual.is_empty(), "link {} has no visual", l.name);
    }

    let tip_of = |tf: &FrameTransforms| -> Vector3<f64> {
        let mut pose = BTreeMap::new();
        pose.insert(
            "base_link".to_string(),
            (Matrix3::identity(), Vector3::zeros()),
        );
        for t in &tf.transforms {
            let (rp, op) = pose[&t.parent_frame_id];
            let (p, q) = (t.translation.unwrap(), t.rotation.unwrap());
            let rot = UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z));
            let rc: Matrix3<f64> = rp * rot.to_rotation_matrix().into_inner();
            pose.insert(
                t.child_frame_id.clone(),
                (rc, op + rp * Vector3::new(p.x, p.y, p.z)),
            );
        }
        pose["tool_tip"].1
    };
    let (mut n_tf, mut n_scene, mut n_robot, mut touched) = (0, 0, 0, false);
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        let at = |t: u64| {
            let k = r
                .records
                .iter()
                .position(|x| (x.t * 1e9).round() as u64 == t)
                .expect("a record at the message's time");
            &r.records[k]
        };
        match m.channel.topic.as_str() {
            "/robot_description" => {
                n_robot += 1;
                assert_eq!(m.log_time, 0);
                assert_eq!(json(&m.data)["data"].as_str().unwrap(), urdf);
            }
            "/tf" => {
                n_tf += 1;
                let tf = FrameTransforms::decode(&m.data[..]).unwrap();
                assert_eq!(tf.transforms.len(), 5);
                let rec = at(m.log_time);
                let want = model.tip_position(&rec.link_angle);
                assert!((tip_of(&tf) - want).norm() < 1e-9, "t = {}", rec.t);
            }
            "/scene" => {
                n_scene += 1;
                let s = SceneUpdate::decode(&m.data[..]).unwrap();
                let rec = at(m.log_time);
                let ids: Vec<&str> = s.entities.iter().map(|e| e.id.as_str()).collect();
                assert_eq!(ids, ["plate", "contact_force"]);
                assert!(s.entities.iter().all(|e| e.frame_id == "base_link"));
                let contact = rec.contact_force > 0.0;
                touched |= contact;
                let red = s.entities[0].cubes[0].color.unwrap().r > 0.8;
                assert_eq!(red, contact, "t = {}", rec.t);
                let arrows = &s.entities[1].arrows;
                assert_eq!(arrows.len(), usize::from(contact));
                if let Some(a) = arrows.first() {
                    let len = a.shaft_length + a.head_length;
                    assert!((len - 0.002 * rec.contact_force).abs() < 1e-12);
                }
            }
            _ => {}
        }
    }
    assert_eq!(n_robot, 1);
    assert!(touched, "the run touched the plate");
    assert_eq!(n_tf, scene_count(&r.records));
    assert_eq!(n_scene, n_tf);
    let _ = std::fs::remove_dir_all(&dir);
}
