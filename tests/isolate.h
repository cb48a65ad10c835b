// Runs a piece of a test in a forked child, so a call that takes the process down (a crash, a
// sanitizer report, std::terminate from a worker thread) fails one check instead of ending the
// whole test run. The child writes its findings to a pipe; the parent collects them.
#pragma once

#include "doctest.h"

#include <csignal>
#include <cstdio>
#include <functional>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

struct Isolated {
    std::string out;    // what body returned
    int signal = 0;     // the signal that ended the child, or 0
    int exit_code = 0;  // its exit status when it ended normally (non-zero: a sanitizer report)
};

inline Isolated run_isolated(const std::function<std::string()> &body) {
    int fds[2];
    REQUIRE(pipe(fds) == 0);
    std::fflush(stdout);
    std::fflush(stderr);
    pid_t pid = fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
        // The child dies quietly: doctest's crash report belongs to the parent.
        for (int sig : {SIGABRT, SIGSEGV, SIGFPE, SIGILL, SIGBUS}) std::signal(sig, SIG_DFL);
        close(fds[0]);
        std::string r = body();
        if (write(fds[1], r.data(), r.size()) < 0) _exit(3);
        close(fds[1]);
        std::fflush(stdout);
        _exit(0);
    }
    close(fds[1]);
    Isolated res;
    char buf[512];
    ssize_t k;
    while ((k = read(fds[0], buf, sizeof buf)) > 0) res.out.append(buf, (size_t)k);
    close(fds[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    if (WIFSIGNALED(status)) res.signal = WTERMSIG(status);
    else res.exit_code = WEXITSTATUS(status);
    return res;
}
