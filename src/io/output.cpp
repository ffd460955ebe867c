#include "quadjoule/io/output.hpp"

#include <fmt/format.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <iostream>
#include <cerrno>
#include <cstdint>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>

#include "quadjoule/io/error.hpp"

namespace quadjoule {

void ensure_directory(const std::filesystem::path& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw IoError(fmt::format("{}: cannot create directory: {}", dir.string(), ec.message()));
}

namespace {

/// Writes `contents` to `tmp` with POSIX calls, so that a failure names its errno; removes `tmp` on failure.
// POSIX calls rather than a stream, so that a failure reports its errno (no space left, read-only). Each
// failure removes the temporary and throws IoError naming it.
IoError temporary_failed(const std::filesystem::path& tmp, const std::string& what, int err) {
  std::error_code ignore;
  std::filesystem::remove(tmp, ignore);
  return IoError(fmt::format("{}: {}: {}", tmp.string(), what, std::strerror(err)));
}

int open_temporary(const std::filesystem::path& tmp) {
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw IoError(fmt::format("{}: cannot write: {}", tmp.string(), std::strerror(errno)));
  return fd;
}

/// Writes all of `contents` to `fd`; on failure closes it and throws.
void write_all(int fd, const std::filesystem::path& tmp, std::string_view contents) {
  std::size_t done = 0;
  while (done < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + done, contents.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : EIO;
      ::close(fd);
      throw temporary_failed(tmp, "write failed", err);
    }
    done += static_cast<std::size_t>(n);
  }
}

void close_temporary(int fd, const std::filesystem::path& tmp) {
  if (::close(fd) != 0) throw temporary_failed(tmp, "write failed", errno);
}

void write_temporary(const std::filesystem::path& tmp, std::string_view contents) {
  const int fd = open_temporary(tmp);
  write_all(fd, tmp, contents);
  close_temporary(fd, tmp);
}

std::filesystem::path temporary_for(const std::filesystem::path& path) {
  return path.string() + fmt::format(".tmp.{}", static_cast<long>(::getpid()));
}

/// The canonical paths of the directories this process holds (TreeLock): a lock below one of them is
/// its own nesting, not another run's.
std::mutex& held_mutex() {
  static std::mutex m;
  return m;
}
std::vector<std::filesystem::path>& held_directories() {
  static std::vector<std::filesystem::path> held;
  return held;
}

}  // namespace

TreeLock::TreeLock(const std::filesystem::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw IoError(fmt::format("{}: cannot open the output directory: {}", dir.string(), std::strerror(errno)));
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    ::close(fd);
    throw IoError(err == EWOULDBLOCK ? fmt::format("{}: another quadjoule run is writing to this directory or inside it (choose another --out, or wait)",
                                                   dir.string())
                                     : fmt::format("{}: cannot lock the output directory: {}", dir.string(), std::strerror(err)));
  }
  fds_.push_back(fd);
  std::error_code ec;
  held_ = std::filesystem::canonical(dir, ec);
  if (ec) held_ = std::filesystem::absolute(dir, ec);
  const std::lock_guard<std::mutex> guard(held_mutex());
  const std::vector<std::filesystem::path>& mine = held_directories();
  for (std::filesystem::path up = held_.parent_path(); !up.empty(); up = up.parent_path()) {
    if (std::find(mine.begin(), mine.end(), up) == mine.end()) {
      const int ufd = ::open(up.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
      if (ufd >= 0) {  // a directory above that cannot be opened (no read permission) is not one a run writes to
        if (::flock(ufd, LOCK_SH | LOCK_NB) != 0) {
          const int err = errno;
          ::close(ufd);
          if (err == EWOULDBLOCK) {
            for (const int f : fds_) ::close(f);
            fds_.clear();
            throw IoError(fmt::format("{}: another quadjoule run is writing to {}, which holds this directory (choose an --out outside it, or wait)",
                                      dir.string(), up.string()));
          }
        } else {
          fds_.push_back(ufd);
        }
      }
    }
    if (up == up.root_path()) break;
  }
  held_directories().push_back(held_);
}

void TreeLock::release() {
  if (fds_.empty()) return;
  for (const int f : fds_) ::close(f);  // releases the locks
  fds_.clear();
  const std::lock_guard<std::mutex> guard(held_mutex());
  std::vector<std::filesystem::path>& mine = held_directories();
  const auto it = std::find(mine.begin(), mine.end(), held_);
  if (it != mine.end()) mine.erase(it);
}

TreeLock::~TreeLock() { release(); }

namespace {
/// Removes the directories from `dir` up to `top` (both included) that are empty: those an abandoned
/// output created (`plan --out N/deep/o` stopped leaves neither N nor N/deep). Stops at the first that is
/// not empty; `top` empty: nothing was created.
void remove_created(const std::filesystem::path& dir, const std::filesystem::path& top) {
  if (top.empty()) return;
  for (std::filesystem::path p = dir; !p.empty(); p = p.parent_path()) {
    if (::rmdir(p.c_str()) != 0 || p == top) return;
  }
}

/// Creates `dir` and its missing parents (`created`: the topmost of them, empty for none) and takes its
/// tree lock; a refused lock removes the directories it created.
TreeLock lock_output_directory(const std::filesystem::path& dir, std::filesystem::path& created) {
  std::error_code ec;
  created.clear();  // the topmost directory of dir's that is not there yet
  for (std::filesystem::path p = dir; !p.empty() && !std::filesystem::exists(p, ec); p = p.parent_path()) created = p;
  ensure_directory(dir);
  try {
    return TreeLock(dir);
  } catch (...) {
    remove_created(dir, created);
    throw;
  }
}
}  // namespace

namespace {

/// SIGINT and SIGTERM held back (not ignored) for the object's life: a Ctrl-C during a publication takes
/// effect once it is done.
class SignalsHeld {
 public:
  SignalsHeld() {
    sigset_t block;
    sigemptyset(&block);
    sigaddset(&block, SIGINT);
    sigaddset(&block, SIGTERM);
    ::sigprocmask(SIG_BLOCK, &block, &old_);
  }
  ~SignalsHeld() { ::sigprocmask(SIG_SETMASK, &old_, nullptr); }
  SignalsHeld(const SignalsHeld&) = delete;
  SignalsHeld& operator=(const SignalsHeld&) = delete;

 private:
  sigset_t old_{};
};

}  // namespace

void check_regular_or_absent(const std::filesystem::path& path, const std::string& what) {
  std::error_code ec;
  const auto st = std::filesystem::symlink_status(path, ec);
  if (!ec && std::filesystem::exists(st) && st.type() != std::filesystem::file_type::regular)
    throw IoError(fmt::format("{}{}: is {}, not a regular file: quadjoule replaces only regular files", what.empty() ? "" : what + " ", path.string(),
                              st.type() == std::filesystem::file_type::directory ? "a directory"
                              : st.type() == std::filesystem::file_type::symlink ? "a symbolic link"
                              : st.type() == std::filesystem::file_type::fifo    ? "a FIFO"
                                                                                 : "a device or special file"));
}

void check_replaceable(const std::filesystem::path& path, const std::string& what) {
  check_regular_or_absent(path, what);
  std::error_code ec;
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  if (!std::filesystem::is_directory(dir, ec))
    throw IoError(fmt::format("{}{}: the directory {} does not exist", what.empty() ? "" : what + " ", path.string(), dir.string()));
}

StagedFile::StagedFile(std::filesystem::path path) : path_(std::move(path)), tmp_(temporary_for(path_)) {}

StagedFile::~StagedFile() {
  if (!staged_) return;
  std::error_code ignore;
  std::filesystem::remove(tmp_, ignore);
}

void StagedFile::stage(std::string_view contents) {
  check_replaceable(path_, "");
  staged_ = true;  // from here a failed write's partial temporary is removed too
  write_temporary(tmp_, contents);
}

void StagedFile::publish() {
  std::error_code ec;
  std::filesystem::rename(tmp_, path_, ec);
  if (ec) throw IoError(fmt::format("{}: cannot rename into place: {}", path_.string(), ec.message()));
  staged_ = false;
}

void write_file_atomic(const std::filesystem::path& path, std::string_view contents) {
  check_replaceable(path, "");
  const std::filesystem::path tmp = temporary_for(path);
  write_temporary(tmp, contents);
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignore;
    std::filesystem::remove(tmp, ignore);
    throw IoError(fmt::format("{}: cannot rename into place: {}", path.string(), ec.message()));
  }
}

namespace {

/// The writer's process id of a temporary named `<target>.tmp.<pid>` (temporary_for), or 0 for any
/// other name.
long temporary_owner(const std::string& name) {
  const auto at = name.rfind(".tmp.");
  if (at == std::string::npos || at == 0) return 0;
  long pid = 0;
  const char* first = name.data() + at + 5;
  const char* last = name.data() + name.size();
  const auto [end, ec] = std::from_chars(first, last, pid);
  return ec == std::errc() && end == last && pid > 0 ? pid : 0;
}

/// Removes the temporaries a writer that no longer runs left in `dir` (a kill -9 between its writes and
/// its renames). Called with the directory's lock held, so no live set is writing there; a temporary whose
/// process still runs (a single file written without the lock) is left alone.
void sweep_stale_temporaries(const std::filesystem::path& dir) {
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    std::error_code kind;
    if (!e.is_regular_file(kind)) continue;
    const long pid = temporary_owner(e.path().filename().string());
    if (pid == 0 || pid == static_cast<long>(::getpid())) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // alive, or not ours to judge
    std::error_code ignore;
    std::filesystem::remove(e.path(), ignore);
  }
}

}  // namespace

OutputSet::OutputSet(std::filesystem::path dir) : dir_(std::move(dir)), lock_(lock_output_directory(dir_, created_)) {
  sweep_stale_temporaries(dir_);
}

void OutputSet::remove_temporaries() const {
  for (const auto& [tmp, target] : staged_) {
    std::error_code ignore;
    std::filesystem::remove(tmp, ignore);
  }
}

OutputSet::~OutputSet() {
  for (Stream& f : streams_)
    if (f.fd >= 0) ::close(f.fd);
  if (!committed_) remove_temporaries();
  lock_.release();
  if (!committed_) remove_created(dir_, created_);  // only the empty ones; failure is harmless
}

void OutputSet::add(const std::string& name, std::string_view contents) {
  const std::filesystem::path target = dir_ / name;
  const std::filesystem::path tmp = temporary_for(target);
  write_temporary(tmp, contents);
  std::erase_if(staged_, [&](const auto& s) { return s.second == target; });  // the same temporary, rewritten
  std::erase_if(checksums_, [&](const auto& c) { return c.first == name; });
  std::erase(removals_, target);
  staged_.emplace_back(tmp, target);
  checksums_.emplace_back(name, fnv1a64_hex(contents));
}

std::string OutputSet::staged(const std::string& name) const {
  const std::filesystem::path target = dir_ / name;
  for (const auto& [tmp, staged_target] : staged_)
    if (staged_target == target) return read_text_file(tmp.string());
  throw IoError(fmt::format("{}: nothing staged under this name", target.string()));
}

void OutputSet::remove(const std::string& name) { removals_.push_back(dir_ / name); }

std::size_t OutputSet::open(const std::string& name) {
  const std::filesystem::path target = dir_ / name;
  Stream f;
  f.name = name;
  f.tmp = temporary_for(target);
  f.fd = open_temporary(f.tmp);
  staged_.emplace_back(f.tmp, target);
  streams_.push_back(std::move(f));
  return streams_.size() - 1;
}

void OutputSet::append(std::size_t stream, std::string_view data) {
  Stream& f = streams_.at(stream);
  f.fnv = fnv1a64_update(f.fnv, data);
  f.buffer += data;
  if (f.buffer.size() >= (std::size_t{1} << 16)) flush(f);
}

void OutputSet::flush(Stream& f) {
  if (f.fd < 0) throw IoError(fmt::format("{}: written after it was closed", f.tmp.string()));
  const int fd = f.fd;
  f.fd = -1;  // write_all closes it on failure
  write_all(fd, f.tmp, f.buffer);
  f.fd = fd;
  f.buffer.clear();
}

void OutputSet::commit() {
  for (Stream& f : streams_) {
    flush(f);
    const int fd = f.fd;
    f.fd = -1;
    close_temporary(fd, f.tmp);
  }
  write_manifest();  // staged last, so renamed last
  const SignalsHeld held;  // a Ctrl-C during the renames takes effect once they are done
  std::string error;
  for (const auto& [tmp, target] : staged_) {
    std::error_code ec;
    std::filesystem::rename(tmp, target, ec);
    if (ec && error.empty()) error = fmt::format("{}: cannot rename into place: {}", target.string(), ec.message());
  }
  for (const auto& path : removals_) {
    std::error_code ignore;
    std::filesystem::remove(path, ignore);
  }
  committed_ = true;
  remove_temporaries();  // what a failed rename left
  if (!error.empty()) throw IoError(error);
}

namespace {

/// A manifest's set id for a new set or tree in `dir`: unique to this process, this moment and `dir`.
std::string new_set_id(const std::filesystem::path& dir) {
  return fnv1a64_hex(fmt::format("{} {} {}", static_cast<long>(::getpid()), std::chrono::system_clock::now().time_since_epoch().count(), dir.string()));
}

/// The set id in `dir`'s manifest.json, empty where it has none or it cannot be read.
std::string set_id_of(const std::filesystem::path& dir) {
  try {
    return read_json_file((dir / kManifestName).string()).at("set_id").get<std::string>();
  } catch (const std::exception&) {
    return {};
  }
}

/// The manifest at `manifest`, none where there is none; one that cannot be read is an InputError
/// naming `what` it was to check.
std::optional<nlohmann::json> read_manifest(const std::filesystem::path& manifest, const std::string& what) {
  std::error_code ec;
  if (!std::filesystem::exists(manifest, ec)) return std::nullopt;
  try {
    return read_json_file(manifest.string());
  } catch (const std::exception& e) {
    throw InputError(fmt::format("{}: cannot be read, so {} cannot be checked against it: {}", manifest.string(), what, e.what()));
  }
}

/// The tree's manifest of the staged entries `names` (below `staging`): each file's checksum, and each
/// directory's set id (empty for one without a manifest of its own).
std::string tree_manifest(const std::filesystem::path& staging, const std::filesystem::path& dir, const std::vector<std::string>& names) {
  nlohmann::json files = nlohmann::json::object(), sets = nlohmann::json::object();
  for (const std::string& name : names) {
    const std::filesystem::path path = staging / name;
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec))
      sets[name] = set_id_of(path);
    else if (std::filesystem::is_regular_file(path, ec))
      files[name] = fnv1a64_hex(read_text_file(path.string()));
  }
  nlohmann::json j;
  j["description"] = "quadjoule output tree: each directory's set id and each file's FNV-1a 64-bit checksum, published before them (docs/cli.md)";
  j["set_id"] = new_set_id(dir);
  j["sets"] = sets;
  j["files"] = files;
  return j.dump(2) + "\n";
}

}  // namespace

void OutputSet::write_manifest() {
  nlohmann::json files = nlohmann::json::object();
  const std::filesystem::path manifest = dir_ / kManifestName;
  // An earlier set's files that this one neither writes nor removes keep their entries (two commands
  // writing into one directory), where that manifest can be read and the file is still there.
  try {
    const nlohmann::json old = read_json_file(manifest.string());
    for (const auto& [name, sum] : old.at("files").items()) {
      const std::filesystem::path path = dir_ / name;
      if (std::find(removals_.begin(), removals_.end(), path) == removals_.end() && std::filesystem::exists(path)) files[name] = sum;
    }
  } catch (const std::exception&) {
  }
  for (const auto& [name, sum] : checksums_) files[name] = sum;
  for (const Stream& f : streams_) files[f.name] = fnv1a64_state_hex(f.fnv);
  const std::string id = new_set_id(dir_);
  nlohmann::json j;
  j["description"] = "quadjoule output set: the FNV-1a 64-bit checksum of each file, written after them (docs/cli.md)";
  j["set_id"] = id;
  j["files"] = files;
  const std::string text = j.dump(2) + "\n";
  const std::filesystem::path tmp = temporary_for(manifest);
  write_temporary(tmp, text);
  std::erase_if(staged_, [&](const auto& st) { return st.second == manifest; });
  staged_.emplace_back(tmp, manifest);
}

void check_in_set(const std::filesystem::path& file, std::string_view contents) {
  const std::filesystem::path manifest = file.parent_path() / kManifestName;
  const std::optional<nlohmann::json> read = read_manifest(manifest, file.filename().string());
  if (!read) return;
  const nlohmann::json& j = *read;
  const auto files = j.find("files");
  if (files == j.end() || !files->is_object()) throw InputError(fmt::format("{}: files: expected an object of checksums", manifest.string()));
  const auto entry = files->find(file.filename().string());
  if (entry == files->end()) return;
  const std::string actual = fnv1a64_hex(contents);
  if (!entry->is_string() || entry->get<std::string>() != actual)
    throw InputError(fmt::format("{}: its checksum {} is not the {} that {} (set {}) lists: files of two runs are mixed (a run killed while it "
                                 "published, a copy or an edit); run the command again",
                                 file.string(), actual, entry->is_string() ? entry->get<std::string>() : std::string("entry"), manifest.string(),
                                 j.value("set_id", std::string("?"))));
}

OutputTree::OutputTree(std::filesystem::path dir) : dir_(std::move(dir)), lock_(lock_output_directory(dir_, created_)) {
  std::error_code ec;
  // With the lock held no other run writes here: a staging or set-aside entry is what a killed run left.
  for (const auto& e : std::filesystem::directory_iterator(dir_, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind(".staging.", 0) == 0 || name.rfind(".old.", 0) == 0) std::filesystem::remove_all(e.path(), ec);
  }
  staging_ = dir_ / fmt::format(".staging.{}", static_cast<long>(::getpid()));
  std::filesystem::create_directory(staging_, ec);
  if (ec) {
    lock_.release();
    throw IoError(fmt::format("{}: cannot create the staging directory: {}", staging_.string(), ec.message()));
  }
}

OutputTree::~OutputTree() {
  std::error_code ignore;
  if (!committed_) std::filesystem::remove_all(staging_, ignore);
  lock_.release();
  if (!committed_) remove_created(dir_, created_);  // only the empty ones
}

void OutputTree::remove(const std::string& name) { removals_.push_back(name); }

void OutputTree::commit() {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(staging_, ec))
    if (e.path().filename() != kManifestName) names.push_back(e.path().filename().string());
  if (ec) throw IoError(fmt::format("{}: cannot list the staging directory: {}", staging_.string(), ec.message()));
  std::sort(names.begin(), names.end());
  // The tree's manifest goes into place first: a run killed during the renames leaves a manifest that
  // names entries still missing or still the earlier run's, which readers refuse (check_tree).
  write_temporary(staging_ / kManifestName, tree_manifest(staging_, dir_, names));
  names.insert(names.begin(), kManifestName);
  const SignalsHeld held;
  const std::string pid = std::to_string(static_cast<long>(::getpid()));
  std::string error;
  std::vector<std::filesystem::path> old;  // what this run replaces, deleted once everything is in place
  for (const std::string& name : names) {
    const std::filesystem::path target = dir_ / name, aside = dir_ / (".old." + pid + "." + name);
    std::error_code e1, e2;
    if (std::filesystem::exists(std::filesystem::symlink_status(target, e1))) {
      std::filesystem::rename(target, aside, e1);
      if (e1) {
        if (error.empty()) error = fmt::format("{}: cannot move the old output aside: {}", target.string(), e1.message());
        continue;
      }
      old.push_back(aside);
    }
    std::filesystem::rename(staging_ / name, target, e2);
    if (e2 && error.empty()) error = fmt::format("{}: cannot rename into place: {}", target.string(), e2.message());
  }
  for (const std::string& name : removals_)
    if (std::find(names.begin(), names.end(), name) == names.end()) old.push_back(dir_ / name);
  for (const auto& path : old) {
    // What cannot be removed (a read-only directory inside it) is said, not left in silence: the next
    // run into this tree sweeps it once it can.
    if (std::filesystem::remove_all(path, ec); ec)
      std::cerr << fmt::format("quadjoule: warning: {}: the earlier output could not be removed ({}); remove it by hand\n", path.string(), ec.message());
  }
  std::filesystem::remove_all(staging_, ec);
  committed_ = true;
  if (!error.empty()) throw IoError(error);
}

void check_tree(const std::filesystem::path& dir, const std::function<bool(const std::string&)>& reads) {
  const std::filesystem::path manifest = dir / kManifestName;
  const std::optional<nlohmann::json> read = read_manifest(manifest, "the tree");
  if (!read) return;
  const nlohmann::json& j = *read;
  std::error_code ec;
  const auto sets = j.find("sets");
  if (sets == j.end()) return;  // an output set's manifest, not a tree's
  const auto files = j.find("files");
  if (!sets->is_object() || files == j.end() || !files->is_object())
    throw InputError(fmt::format("{}: sets, files: expected objects", manifest.string()));
  const std::string tree = j.value("set_id", std::string("?"));
  const auto refuse = [&](const std::string& entry, const std::string& what) {
    return InputError(fmt::format("{}: {} (tree {} in {}): the outputs of two runs are mixed (a run killed while it published); run the command again",
                                  (dir / entry).string(), what, tree, manifest.string()));
  };
  for (const auto& [name, id] : sets->items()) {
    if (!reads(name)) continue;
    if (!std::filesystem::is_directory(dir / name, ec)) throw refuse(name, "missing, and the tree's manifest lists it");
    const std::string actual = set_id_of(dir / name);
    if (!id.is_string() || actual != id.get<std::string>())
      throw refuse(name, fmt::format("holds set {}, not the {} that the tree's manifest lists", actual.empty() ? "(none)" : actual,
                                     id.is_string() ? id.get<std::string>() : std::string("entry")));
  }
  for (const auto& [name, sum] : files->items())
    if (reads(name) && !std::filesystem::is_regular_file(dir / name, ec)) throw refuse(name, "missing, and the tree's manifest lists it");
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (reads(name) && !sets->contains(name) && !files->contains(name)) throw refuse(name, "not in the tree's manifest: an earlier run's");
  }
}

std::uint64_t fnv1a64_update(std::uint64_t h, std::string_view bytes) {
  for (const char c : bytes) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ULL;
  }
  return h;
}

std::string fnv1a64_state_hex(std::uint64_t h) { return fmt::format("{:016x}", h); }

std::string fnv1a64_hex(std::string_view bytes) { return fnv1a64_state_hex(fnv1a64_update(kFnv1a64Basis, bytes)); }

void Table::add_row(const std::vector<double>& row) {
  if (row.size() != columns_.size())
    throw std::logic_error(fmt::format("Table row has {} values for {} columns", row.size(), columns_.size()));
  data_.insert(data_.end(), row.begin(), row.end());
}

std::string csv_header(const std::vector<std::string>& columns) {
  std::string s;
  for (std::size_t c = 0; c < columns.size(); ++c) s += (c ? "," : "") + columns[c];
  return s + '\n';
}

void append_csv_row(std::string& out, const double* row, std::size_t n) {
  for (std::size_t c = 0; c < n; ++c) {
    if (c) out += ',';
    out += fmt::format("{:.10g}", row[c]);
  }
  out += '\n';
}

std::string Table::to_csv() const {
  std::string s = csv_header(columns_);
  for (std::size_t r = 0; r < rows(); ++r) append_csv_row(s, data_.data() + r * columns_.size(), columns_.size());
  return s;
}

Table read_csv(const std::string& path) { return parse_csv(read_text_file(path), path); }

std::string read_text_file(const std::string& path, std::size_t max_bytes) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw InputError(fmt::format("{}: cannot open file", path));
  std::string text;
  char buf[1 << 16];
  while (file.read(buf, sizeof buf) || file.gcount() > 0) {
    text.append(buf, static_cast<std::size_t>(file.gcount()));
    if (text.size() > max_bytes)
      throw InputError(max_bytes >= (std::size_t{1} << 20) ? fmt::format("{}: larger than the {} MiB an input file may have", path, max_bytes >> 20)
                                                             : fmt::format("{}: larger than the {} KiB an input file may have", path, max_bytes >> 10));
  }
  return text;
}

nlohmann::json parse_json(std::string_view text, const std::string& origin) {
  check_json_depth(text, origin);
  try {
    return nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw InputError(fmt::format("{}: not valid JSON: {}", origin, e.what()));
  }
}

nlohmann::json read_json_file(const std::string& path) { return parse_json(read_text_file(path), path); }

void check_json_depth(std::string_view text, const std::string& origin, int max_depth) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    else if (c == '[' || c == '{') {
      if (++depth > max_depth) throw InputError(fmt::format("{}: nests deeper than {} levels", origin, max_depth));
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
}

Table parse_csv(std::string_view text, const std::string& path) {
  std::istringstream in{std::string(text)};
  std::string line;
  std::size_t lineno = 0;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::stringstream ss(line);
    std::string f;
    while (std::getline(ss, f, ',')) header.push_back(f);
    break;
  }
  if (header.empty()) throw InputError(fmt::format("{}:{}: missing CSV header row", path, lineno));
  Table t(header);
  std::vector<double> row;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    row.clear();
    std::size_t start = 0;
    while (true) {
      const std::size_t end = line.find(',', start);
      const std::string field = line.substr(start, end == std::string::npos ? std::string::npos : end - start);
      const std::size_t col = row.size();
      const std::string colname = col < header.size() ? input_excerpt(header[col]) : fmt::format("#{}", col + 1);
      double v = 0.0;
      const char* b = field.data();
      while (*b == ' ') ++b;
      const char* e = field.data() + field.size();
      auto [ptr, ec] = std::from_chars(b, e, v);
      while (ptr != e && *ptr == ' ') ++ptr;
      if (ec != std::errc() || ptr != e)
        throw InputError(fmt::format("{}:{}: column {}: '{}' is not a number", path, lineno, colname, input_excerpt(field)));
      if (!std::isfinite(v))
        throw InputError(fmt::format("{}:{}: column {}: value {} is not finite", path, lineno, colname, input_excerpt(field)));
      row.push_back(v);
      if (end == std::string::npos) break;
      start = end + 1;
    }
    if (row.size() != header.size())
      throw InputError(fmt::format("{}:{}: expected {} fields, found {}", path, lineno, header.size(), row.size()));
    t.add_row(row);
  }
  return t;
}

}  // namespace quadjoule
