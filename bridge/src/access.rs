//! Who may steer the loop through the bridge.
//!
//! Reading (`status`, `get_param`, telemetry) is always allowed: the same
//! data is published anyway. Requests that change the loop (`switch`,
//! `set_gain`, `set_target`, `set_param`) are refused unless the bridge runs
//! with `--allow-control`; with `--token-file` they must also carry the
//! token of that file. Every refusal names its reason and the fix.

use anyhow::{bail, Context, Result};
use shm_types::RequestCode;
use std::path::Path;

/// Capacity of `ControlRequest::token`.
pub const TOKEN_CAPACITY: usize = 64;

/// True for requests that change the loop.
pub fn mutates(code: RequestCode) -> bool {
    match code {
        RequestCode::Status | RequestCode::GetParam => false,
        RequestCode::Switch
        | RequestCode::SetGain
        | RequestCode::SetTarget
        | RequestCode::SetParam => true,
    }
}

/// The servoctl subcommand that sends `code`, for messages.
pub fn command_name(code: RequestCode) -> &'static str {
    match code {
        RequestCode::Status => "status",
        RequestCode::Switch => "switch",
        RequestCode::SetGain => "gain",
        RequestCode::SetTarget => "target",
        RequestCode::GetParam => "params",
        RequestCode::SetParam => "set",
    }
}

/// Reads a token file: its content without surrounding whitespace, 1 to
/// 64 bytes of UTF-8.
pub fn read_token(path: &Path) -> Result<String> {
    let raw = std::fs::read_to_string(path)
        .with_context(|| format!("--token-file {}: cannot read it", path.display()))?;
    let token = raw.trim();
    if token.is_empty() {
        bail!("--token-file {}: the file is empty", path.display());
    }
    if token.len() > TOKEN_CAPACITY {
        bail!(
            "--token-file {}: the token has {} bytes, at most {TOKEN_CAPACITY} fit in a request",
            path.display(),
            token.len()
        );
    }
    Ok(token.to_string())
}

/// Equality that takes the same time wherever the first difference is.
fn same_token(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The access policy of one bridge.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Access {
    pub allow_control: bool,
    /// Token every changing request must carry, if any.
    pub token: Option<String>,
}

impl Access {
    /// Read-only: the default.
    pub fn read_only() -> Self {
        Self {
            allow_control: false,
            token: None,
        }
    }

    /// `Ok` when a request `code` carrying `token` may pass; otherwise the
    /// message of the refusal.
    pub fn check(&self, code: RequestCode, token: &str, namespace: &str) -> Result<(), String> {
        if !mutates(code) {
            return Ok(());
        }
        let what = command_name(code);
        if !self.allow_control {
            return Err(format!(
                "servod-bridge for namespace {namespace} is read-only: `{what}` is refused \
                 (start the bridge with --allow-control to accept control requests)"
            ));
        }
        match &self.token {
            None => Ok(()),
            Some(_) if token.is_empty() => Err(format!(
                "servod-bridge for namespace {namespace} needs an access token for `{what}`: \
                 pass the bridge's token file with `servoctl --remote ENDPOINT --token-file FILE`"
            )),
            Some(expected) if !same_token(expected, token) => Err(format!(
                "wrong access token: servod-bridge for namespace {namespace} refused `{what}` \
                 (check the file given to --token-file)"
            )),
            Some(_) => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reading_is_allowed_even_when_read_only() {
        let a = Access::read_only();
        assert!(a.check(RequestCode::Status, "", "rig").is_ok(), "status");
        assert!(a.check(RequestCode::GetParam, "", "rig").is_ok(), "params");
    }

    #[test]
    fn a_read_only_bridge_refuses_every_changing_request_naming_the_flag() {
        let a = Access::read_only();
        for code in [
            RequestCode::Switch,
            RequestCode::SetGain,
            RequestCode::SetTarget,
            RequestCode::SetParam,
        ] {
            let e = a.check(code, "", "rig").expect_err("refused");
            assert!(e.contains("read-only"), "{code:?}: {e}");
            assert!(e.contains("--allow-control"), "{code:?} names the fix: {e}");
        }
    }

    #[test]
    fn with_a_token_only_the_matching_token_passes() {
        let a = Access {
            allow_control: true,
            token: Some("k3y".into()),
        };
        assert!(a.check(RequestCode::Switch, "k3y", "rig").is_ok(), "match");
        let e = a
            .check(RequestCode::Switch, "k3Y", "rig")
            .expect_err("wrong");
        assert!(e.contains("wrong access token"), "{e}");
        let e = a
            .check(RequestCode::Switch, "", "rig")
            .expect_err("missing");
        assert!(e.contains("--token-file"), "names the fix: {e}");
        assert!(
            a.check(RequestCode::Switch, "k3y-longer", "rig").is_err(),
            "a longer token with the right prefix is wrong"
        );
    }

    #[test]
    fn allow_control_without_token_accepts_changes() {
        let a = Access {
            allow_control: true,
            token: None,
        };
        assert!(
            a.check(RequestCode::SetGain, "", "rig").is_ok(),
            "no token needed"
        );
    }

    #[test]
    fn token_files_are_trimmed_and_bounded() {
        let dir = std::env::temp_dir().join(format!("bridge-access-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let ok = dir.join("ok");
        std::fs::write(&ok, "  s3cret\n").expect("write");
        assert_eq!(read_token(&ok).expect("valid"), "s3cret", "trimmed");
        let empty = dir.join("empty");
        std::fs::write(&empty, "\n").expect("write");
        assert!(read_token(&empty).is_err(), "empty token refused");
        let long = dir.join("long");
        std::fs::write(&long, "x".repeat(65)).expect("write");
        let e = read_token(&long).expect_err("too long");
        assert!(e.to_string().contains("at most 64"), "{e}");
        assert!(read_token(&dir.join("missing")).is_err(), "missing file");
    }
}
