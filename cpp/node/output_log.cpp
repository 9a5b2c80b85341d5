// Copyright aerloc authors.
#include "output_log.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace aerloc_node {

std::string log_out_problem(const std::string& out, const std::vector<std::pair<std::string, std::string>>& inputs) {
  struct stat o {};
  if (lstat(out.c_str(), &o) != 0) return {};  // does not exist (or is unreachable: said when written)
  if (!S_ISREG(o.st_mode)) {
    const char* kind = S_ISLNK(o.st_mode)                         ? "a symbolic link"
                       : S_ISDIR(o.st_mode)                       ? "a directory"
                       : S_ISFIFO(o.st_mode)                      ? "a FIFO"
                       : S_ISCHR(o.st_mode) || S_ISBLK(o.st_mode) ? "a device"
                                                                  : "not a regular file";
    return "--log-out '" + out + "' exists and is " + kind + ": refusing to replace it (give a new or regular file)";
  }
  for (const auto& [option, path] : inputs) {
    struct stat i {};
    if (!path.empty() && stat(path.c_str(), &i) == 0 && i.st_dev == o.st_dev && i.st_ino == o.st_ino)
      return "--log-out '" + out + "' is the same file as " + option + " '" + path + "': refusing to overwrite an input";
  }
  return {};
}

PartialFile::PartialFile(std::string destination)
    : destination_(std::move(destination)), path_(destination_ + ".partial." + std::to_string(getpid())) {
  const int fd = open(path_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) {
    problem_ = "cannot write LCM log '" + destination_ + "': " + std::strerror(errno);
    done_ = true;  // nothing of ours to remove
    return;
  }
  close(fd);
}

PartialFile::~PartialFile() {
  if (!done_) std::remove(path_.c_str());
}

std::string PartialFile::commit() {
  done_ = true;
  if (std::rename(path_.c_str(), destination_.c_str()) == 0) return {};
  const std::string problem = "cannot write LCM log '" + destination_ + "': " + std::strerror(errno);
  std::remove(path_.c_str());
  return problem;
}

}  // namespace aerloc_node
