//! `#[derive(Reduced)]`'s error messages, pinned by trybuild.
//!
//! Each `tests/ui/**/*_fail.rs` must fail to compile with the error in its
//! `.stderr` (passing uses are covered by `generated/` and the `routh`
//! crate's doctest). Regenerate the expected output with
//! `TRYBUILD=overwrite cargo test -p routh-macros --test ui`, and read it.
//!
//! The cases live in this crate, whose only dev-dependency is trybuild,
//! so trybuild's own project builds the macro and the engine (for the
//! host) and nothing else.
//!
//! trybuild builds the cases in its own project, `target/tests/trybuild/routh-macros`,
//! which is the `CARGO_MANIFEST_DIR` the derive resolves `#[model = …]`
//! against. The cases under `ui/model/` read a model file, so they climb
//! out of it with `../../../../`; that holds only for the default target
//! directory, `<workspace>/target`, and they are skipped under another one
//! (`CARGO_TARGET_DIR`). The cases directly under `ui/` fail before any
//! file is read.

use std::path::Path;

#[test]
fn derive_errors() {
    // CI lints by compiling the workspace with clippy (`.ci/run`); the
    // cases' expected output is rustc's alone.
    std::env::remove_var("RUSTC_WORKSPACE_WRAPPER");
    if default_target_dir() {
        unoptimised_project();
    }
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*_fail.rs");
    if default_target_dir() {
        t.compile_fail("tests/ui/model/*_fail.rs");
    } else {
        eprintln!(
            "derive_ui: not in <workspace>/target, so skipping ui/model/ \
             (its model paths are relative to target/tests/trybuild/routh-macros)"
        );
    }
}

/// trybuild's project builds the macro and the engine in a target directory
/// of its own (`target/tests/trybuild`), with the workspace's profiles, only
/// to see the cases fail: unoptimised, it builds in a fraction of the time
/// (the optimised build took three and a half minutes of a fresh clone's
/// CI). Cargo reads `.cargo/config.toml` from the project's parent
/// directories, and a config's profiles override the manifest's.
fn unoptimised_project() {
    let Some(workspace) = Path::new(env!("CARGO_MANIFEST_DIR")).parent() else {
        return;
    };
    let dir = workspace.join("target/tests/trybuild/.cargo");
    let mut config = String::from(
        "# Written by macros/tests/ui.rs: trybuild's project, unoptimised.\n\
         [profile.dev]\nopt-level = 0\ndebug = false\n\
         [profile.dev.build-override]\nopt-level = 0\ndebug = false\n\
         [profile.dev.package.\"*\"]\nopt-level = 0\ndebug = false\n",
    );
    for member in [
        "routh-cas",
        "routh-runtime",
        "routh-compiler",
        "routh-analysis",
    ] {
        config.push_str(&format!("[profile.dev.package.{member}]\nopt-level = 0\n"));
    }
    // Best effort: without it the cases still run, optimised.
    let _ = std::fs::create_dir_all(&dir)
        .and_then(|()| std::fs::write(dir.join("config.toml"), config));
}

/// Whether this test binary was built in `<workspace>/target`, and that
/// directory's parent is the workspace (not a symlink elsewhere), so that
/// `target/tests/trybuild/routh-macros/../../../..` is the workspace.
fn default_target_dir() -> bool {
    let Some(workspace) = Path::new(env!("CARGO_MANIFEST_DIR")).parent() else {
        return false;
    };
    let real = |p: &Path| p.canonicalize().ok();
    match (
        std::env::current_exe().ok().as_deref().and_then(real),
        real(&workspace.join("target")),
        real(workspace),
    ) {
        (Some(exe), Some(target), Some(workspace)) => {
            exe.starts_with(&target) && target.parent() == Some(workspace.as_path())
        }
        _ => false,
    }
}
