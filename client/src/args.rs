//! Checks of what a user typed, made before anything is sent or started.

use crate::rpc::Refused;
use anyhow::Result;

/// Checks a name that travels in a `FixedText<N>`.
pub fn check_name(name: &str, capacity: usize, what: &str) -> Result<(), Refused> {
    if name.is_empty() {
        Err(Refused::local(format!("{what} must not be empty")))
    } else if name.len() > capacity {
        Err(Refused::local(format!(
            "{what} {} is {} bytes, longer than {capacity}",
            shorten(name),
            name.len()
        )))
    } else {
        Ok(())
    }
}

/// A scheme name servod knows (checked here, before anything is started).
pub fn check_scheme(name: &str, flag: &str) -> Result<(), Refused> {
    check_name(name, 48, flag)?;
    if !shm_types::SCHEME_NAMES.contains(&name) {
        return Err(Refused::local(format!(
            "{flag} {}: unknown scheme; available: {}",
            shorten(name),
            shm_types::SCHEME_NAMES.join(", ")
        )));
    }
    Ok(())
}

/// `s` quoted, cut to its first 40 characters: an error message never
/// echoes a 100 kB argument.
pub fn shorten(s: &str) -> String {
    match s.char_indices().nth(40) {
        Some((end, _)) => format!("{:?}…", &s[..end]),
        None => format!("{s:?}"),
    }
}

/// A path given on the command line: not empty, at most `PATH_MAX` bytes.
pub fn check_path(path: &std::path::Path, flag: &str) -> Result<(), Refused> {
    let len = path.as_os_str().len();
    if len == 0 {
        return Err(Refused::local(format!("{flag} must not be empty")));
    }
    if len >= libc::PATH_MAX as usize {
        return Err(Refused::local(format!(
            "{flag} is {len} bytes, longer than a path can be ({})",
            libc::PATH_MAX
        )));
    }
    Ok(())
}

/// Fastest `watch --rate`, Hz (the loop's own rate).
pub const MAX_WATCH_RATE_HZ: f64 = 1000.0;

/// Largest translation a target may have, m (the daemon's plausible scene).
pub const MAX_TARGET_M: f64 = 100.0;

/// Smallest target depth in front of the camera, m (servod's own bound:
/// the desired features X/Z, Y/Z of a nearer target are unbounded).
pub const MIN_TARGET_DEPTH_M: f64 = 0.01;

/// A pose typed by a user (translation m, θu deg) → wire values (m, rad).
pub fn pose_from_user(t_m: &[f64], thetau_deg: &[f64], flag: &str) -> Result<[f64; 6], Refused> {
    if t_m.len() != 3 || thetau_deg.len() != 3 {
        return Err(Refused::local(format!(
            "{flag} needs 3 translation and 3 rotation values"
        )));
    }
    if !t_m.iter().chain(thetau_deg).all(|v| v.is_finite()) {
        return Err(Refused::local(format!(
            "{flag}: every value must be a finite number"
        )));
    }
    if t_m.iter().any(|v| v.abs() > MAX_TARGET_M) {
        return Err(Refused::local(format!(
            "{flag}: each translation must be within ±{MAX_TARGET_M} m, got {t_m:?}"
        )));
    }
    if t_m[2] < MIN_TARGET_DEPTH_M {
        return Err(Refused::local(format!(
            "{flag}: the target must be at least {MIN_TARGET_DEPTH_M} m in front of the camera \
             (translation z), got {} m",
            t_m[2]
        )));
    }
    let angle = thetau_deg.iter().map(|v| v * v).sum::<f64>().sqrt();
    if angle > 180.0 {
        return Err(Refused::local(format!(
            "{flag}: |θu| must be at most 180°, got {angle}°"
        )));
    }
    let r = |d: f64| d.to_radians();
    Ok([
        t_m[0],
        t_m[1],
        t_m[2],
        r(thetau_deg[0]),
        r(thetau_deg[1]),
        r(thetau_deg[2]),
    ])
}
