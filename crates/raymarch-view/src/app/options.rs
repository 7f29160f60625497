//! The viewer's options, checked before anything opens: ranges, the
//! automation flags that need each other, and the screenshot folders.

use crate::{ViewError, ViewOptions};
use raymarch::render;
use raymarch::render::frames::has_pattern;
use raymarch_gpu::session::check_output_dir;
use std::path::{Path, PathBuf};

/// Refuses options out of range, automation flags without the one they
/// need, and screenshots into a folder that does not exist.
pub(super) fn check(opts: &ViewOptions) -> Result<(), ViewError> {
    if opts.frames == Some(0) {
        return Err(ViewError::Options("--frames must be at least 1".into()));
    }
    if opts.screenshot.is_some() && opts.frames.is_none() {
        return Err(ViewError::Options(
            "--screenshot needs --frames (the frame to write)".into(),
        ));
    }
    if let Some(p) = &opts.reload_screenshots {
        if !has_pattern(p) {
            return Err(ViewError::Options(format!(
                "--reload-screenshots {p}: the pattern needs a load number such as %d or %04d"
            )));
        }
    }
    if opts.exit_after_load.is_some() && opts.reload_screenshots.is_none() {
        return Err(ViewError::Options(
            "--exit-after-load needs --reload-screenshots".into(),
        ));
    }
    for (name, v) in [("--width", opts.width), ("--height", opts.height)] {
        if v.is_some_and(|v| v == 0 || v > render::settings::MAX_SIDE) {
            return Err(ViewError::Options(format!(
                "{name} must be in 1..={}, got {}",
                render::settings::MAX_SIDE,
                v.unwrap_or(0)
            )));
        }
    }
    if !(1..=16).contains(&opts.cpu_scale) {
        return Err(ViewError::Options(format!(
            "--cpu-scale must be in 1..=16, got {}",
            opts.cpu_scale
        )));
    }
    if opts.time.is_some_and(|t| !t.is_finite()) {
        return Err(ViewError::Options("--time must be finite".into()));
    }
    for p in opts
        .screenshot
        .iter()
        .map(PathBuf::as_path)
        .chain(opts.reload_screenshots.iter().map(Path::new))
    {
        check_output_dir(p).map_err(ViewError::Options)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_out_of_range_or_alone_are_refused_with_the_flag() {
        let cases = [
            (
                ViewOptions {
                    frames: Some(0),
                    ..Default::default()
                },
                "--frames must be at least 1",
            ),
            (
                ViewOptions {
                    cpu_scale: 17,
                    ..Default::default()
                },
                "--cpu-scale must be in 1..=16, got 17",
            ),
            (
                ViewOptions {
                    exit_after_load: Some(1),
                    ..Default::default()
                },
                "--exit-after-load needs --reload-screenshots",
            ),
            (
                ViewOptions {
                    frames: Some(1),
                    screenshot: Some("no/such/dir/x.png".into()),
                    ..Default::default()
                },
                "cannot write no/such/dir/x.png: directory no/such/dir does not exist",
            ),
        ];
        for (opts, message) in cases {
            assert_eq!(check(&opts).unwrap_err().to_string(), message);
        }
        assert!(check(&ViewOptions::default()).is_ok());
    }
}
