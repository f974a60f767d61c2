//! servoctl starts programs (`demo`, `bench`: servod, viper-sim, cargo) only
//! for the user who runs it. Through sudo (SUDO_UID set) or a setuid bit
//! (effective uid ≠ real uid) those programs would run with another user's
//! rights, and `--servod PATH` / `--viper-sim PATH` or a `CARGO` variable
//! would name any program: so servoctl refuses to spawn anything then.
//! The operator commands (status, switch, gain, target, set, watch…) spawn
//! nothing and work through sudo as `packaging/README.md` describes.

use crate::rpc::Refused;

/// Refuses `command` when servoctl runs through sudo or setuid.
pub fn spawn_allowed(command: &str) -> Result<(), Refused> {
    check(
        std::env::var_os("SUDO_UID").is_some(),
        // SAFETY: getuid/geteuid have no preconditions.
        unsafe { libc::getuid() != libc::geteuid() },
        command,
    )
}

fn check(sudo: bool, setuid: bool, command: &str) -> Result<(), Refused> {
    let how = match (sudo, setuid) {
        (true, _) => "through sudo (SUDO_UID is set)",
        (false, true) => "setuid (effective uid differs from the real uid)",
        (false, false) => return Ok(()),
    };
    Err(Refused::local(format!(
        "servoctl {command} starts programs and refuses to when run {how}: \
         run it as the user who owns the rig, without sudo"
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sudo_or_setuid_refuse_to_spawn_and_a_plain_user_may() {
        assert!(check(false, false, "demo").is_ok(), "a plain user");
        let e = check(true, false, "demo").expect_err("sudo");
        assert!(e.message.contains("sudo"), "{}", e.message);
        let e = check(false, true, "bench").expect_err("setuid");
        assert!(e.message.contains("setuid"), "{}", e.message);
    }
}
