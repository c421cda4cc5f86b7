//! Child processes that die with tacood. On Linux every child tacood starts (randomTrips.py for
//! the demand, a user's external detector) is spawned with `PR_SET_PDEATHSIG = SIGKILL`, so it
//! ends with its parent however that ends, `kill -9` included: nothing is left running.

use std::process::Command;

/// Make `cmd`'s child die when this process does.
pub fn die_with_parent(cmd: &mut Command) -> &mut Command {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt;
        let parent = std::process::id();
        // SAFETY: the hook runs in the forked child before exec; it only calls prctl, getppid
        // and _exit, which are async-signal-safe, and touches no memory shared with the parent.
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The parent may have died before the prctl: then nobody would kill us.
                if libc::getppid() as u32 != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
    }
    cmd
}
