//! Shared by the end-to-end tests: running the real binary.

#![allow(dead_code)]

use std::process::{Command, Output};

/// The `raymarch` binary under test.
pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_raymarch")
}

/// Runs `raymarch args` to completion.
pub fn raymarch(args: &[&str]) -> Output {
    raymarch_env(args, &[])
}

/// Runs `raymarch args` with extra environment variables (and Mesa's
/// device-select layer quiet, as `scripts/test` has it).
pub fn raymarch_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(bin())
        .args(args)
        .envs(env.iter().copied())
        .env("NODEVICE_SELECT", "1")
        .output()
        .expect("run raymarch")
}

/// The process's standard error, as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}
