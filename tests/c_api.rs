//! The C API's test: compiles `tests/c/test_touch.c` with `cc` from PATH against the
//! static library of `softtouch-ffi` (built fresh for this profile) and its header
//! `crates/ffi/include/softtouch.h`, and runs it.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The `libsofttouch_ffi.a` next to this test binary's profile directory.
fn static_lib() -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    // target/<profile>/deps/c_test-xxxx -> target/<profile>/
    let profile = exe.parent().and_then(Path::parent).expect("profile dir");
    profile.join("libsofttouch_ffi.a")
}

#[test]
fn c_touch_test_passes() {
    let lib = static_lib();
    {
        // `cargo test` builds the rlib, not necessarily the staticlib: build it (a no-op
        // when it is up to date), so the C test never links a stale library.
        let status = Command::new(env!("CARGO"))
            .args(["build", "-p", "softtouch-ffi", "--lib"])
            .args(if lib.to_string_lossy().contains("/release/") {
                &["--release"][..]
            } else {
                &[][..]
            })
            .status()
            .expect("cargo build");
        assert!(status.success());
    }
    assert!(lib.exists(), "missing {}", lib.display());
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let ffi = softtouch_tests::repo_root().join("crates/ffi");
    let out_dir = std::env::temp_dir().join(format!("softtouch-ffi-c-{}", std::process::id()));
    std::fs::create_dir_all(&out_dir).unwrap();
    let exe = out_dir.join("test_touch");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let status = Command::new(&cc)
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-O2"])
        .arg("-I")
        .arg(ffi.join("include"))
        .arg(dir.join("c/test_touch.c"))
        .arg(&lib)
        .args(["-lm", "-lpthread", "-ldl", "-o"])
        .arg(&exe)
        .status()
        .unwrap_or_else(|e| panic!("running {cc}: {e}"));
    assert!(status.success(), "compiling the C test failed");
    let out = Command::new(&exe).output().expect("run C test");
    print!("{}", String::from_utf8_lossy(&out.stdout));
    assert!(out.status.success(), "C test failed");
    let _ = std::fs::remove_dir_all(&out_dir);
}
