// Copyright aerloc authors.
//
// Offline mode's output log: it must destroy nothing (not an input, not a file that is not a
// regular one) and no reader may ever see it half-written, so it is written beside the
// destination under a temporary name and renamed once complete.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace aerloc_node {

/// Why `out` cannot be the output log (empty: it can): it exists and is not a regular file
/// (rename() would replace a symlink, FIFO or device node by a regular file), or it is the same
/// file as one of `inputs` ({option, path}; by device and inode, whatever the paths say, so
/// hard links and ../ spellings count).
std::string log_out_problem(const std::string& out, const std::vector<std::pair<std::string, std::string>>& inputs);

/// The temporary file the output log is written to: `destination`.partial.PID, created
/// exclusively and without following a link when constructed, so that an unwritable place is
/// a one-line error before any work and nothing already there is written through.
class PartialFile {
 public:
  explicit PartialFile(std::string destination);
  /// Removes the file unless commit() or keep() was called.
  ~PartialFile();
  PartialFile(const PartialFile&) = delete;
  PartialFile& operator=(const PartialFile&) = delete;

  /// Why it could not be created (empty: it was).
  const std::string& problem() const { return problem_; }
  const std::string& path() const { return path_; }
  /// Renames it to the destination; returns the one-line problem (empty: done; else removed).
  std::string commit();
  /// Leaves it under its temporary name (an incomplete output must not look complete).
  void keep() { done_ = true; }

 private:
  std::string destination_, path_, problem_;
  bool done_ = false;
};

}  // namespace aerloc_node
