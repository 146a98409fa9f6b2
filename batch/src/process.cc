// Child processes for the batch runner: the steps of a job, the pool's workers, sbatch & co.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "omni/batch/runner.h"
#include "omni/core/file_util.h"
#include "process_internal.h"

namespace omni::batch {

namespace internal {

Result<pid_t> Spawn(const std::vector<std::string>& argv, const std::string& stdout_path, const std::string& stderr_path) {
  if (argv.empty()) return InvalidArgumentError("empty command line");
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  // Open the output files before forking, so that errors are reported here.
  const int out = open(stdout_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (out < 0) return IoError("cannot open " + stdout_path + ": " + std::strerror(errno));
  int err = out;
  if (stderr_path != stdout_path) {
    err = open(stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (err < 0) {
      close(out);
      return IoError("cannot open " + stderr_path + ": " + std::strerror(errno));
    }
  }
  const pid_t pid = fork();
  if (pid < 0) {
    close(out);
    if (err != out) close(err);
    return IoError(std::string("fork: ") + std::strerror(errno));
  }
  if (pid == 0) {
    // Child: only async-signal-safe calls until exec.
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
    dup2(out, STDOUT_FILENO);
    dup2(err, STDERR_FILENO);
    execv(args[0], args.data());
    const char msg[] = "exec failed: ";
    (void)!write(STDERR_FILENO, msg, sizeof(msg) - 1);
    (void)!write(STDERR_FILENO, args[0], std::strlen(args[0]));
    (void)!write(STDERR_FILENO, "\n", 1);
    _exit(127);
  }
  close(out);
  if (err != out) close(err);
  return pid;
}

std::optional<int> TryWait(pid_t pid) {
  int status = 0;
  const pid_t r = waitpid(pid, &status, WNOHANG);
  if (r == 0) return std::nullopt;
  if (r < 0) return 255;  // Already reaped or not a child.
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return 255;
}

int Terminate(pid_t pid) {
  kill(pid, SIGTERM);
  for (int i = 0; i < 500; ++i) {  // 10 s for a clean exit, then SIGKILL.
    if (auto rc = TryWait(pid)) return *rc;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  return 128 + SIGKILL;
}

}  // namespace internal

Result<int> RunProcess(const std::vector<std::string>& argv, const std::string& log_path, const std::atomic<bool>* cancel) {
  OMNI_ASSIGN_OR_RETURN(pid_t pid, internal::Spawn(argv, log_path, log_path));
  while (true) {
    if (auto rc = internal::TryWait(pid)) return *rc;
    if (cancel && cancel->load()) return internal::Terminate(pid);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

Result<std::string> CaptureProcess(const std::vector<std::string>& argv) {
  char out_tmpl[] = "/tmp/omni_batch_outXXXXXX";
  char err_tmpl[] = "/tmp/omni_batch_errXXXXXX";
  const int fo = mkstemp(out_tmpl), fe = mkstemp(err_tmpl);
  if (fo < 0 || fe < 0) return IoError("cannot create a temporary file");
  close(fo), close(fe);
  auto cleanup = [&] { unlink(out_tmpl), unlink(err_tmpl); };
  Result<pid_t> pid = internal::Spawn(argv, out_tmpl, err_tmpl);
  if (!pid.ok()) {
    cleanup();
    return pid.status();
  }
  int status = 0;
  waitpid(*pid, &status, 0);
  Result<std::string> out = ReadFileToString(out_tmpl), err = ReadFileToString(err_tmpl);
  cleanup();
  const int rc = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  if (rc != 0) {
    std::string e = err.ok() ? *err : "";
    while (!e.empty() && (e.back() == '\n' || e.back() == ' ')) e.pop_back();
    return FailedPreconditionError(argv[0] + " exited with " + std::to_string(rc) + (e.empty() ? "" : ": " + e));
  }
  return out.ok() ? *out : std::string();
}

}  // namespace omni::batch
