// DieWithParent: called in a freshly forked child (before exec) so that the child is killed when
// the test process that started it dies, even by abort() or SIGKILL, when no destructor runs. Without
// it a crashed test leaves fabloc-server or nginx running, holding ports and temp dirs, and later
// tests meet it.
#pragma once

#include <signal.h>
#include <sys/prctl.h>
#include <sys/types.h>
#include <unistd.h>

namespace fabloc::testing {

// Async-signal-safe: only system calls. `parent` is getpid() read in the parent before fork().
// Returns false when the child must _exit at once: prctl failed, or the parent died between fork()
// and prctl() (the child was then re-parented and no death signal would ever come).
// The death signal follows the thread that forked, not the whole process: start children from a
// thread that outlives them (the tests' main thread).
inline bool DieWithParent(pid_t parent) {
  if (prctl(PR_SET_PDEATHSIG, SIGKILL) != 0) return false;
  return getppid() == parent;
}

}  // namespace fabloc::testing
