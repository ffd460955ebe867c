#pragma once
// Output files: every file is written to a temporary name beside its target and renamed into place, so a
// failed run never leaves a half-written file. CSV files start with a header row of `name_unit` columns.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace quadjoule {

/// Writes `contents` to `path` atomically (temporary file + rename). Throws IoError, also where `path`
/// is there and is not a regular file (check_replaceable).
void write_file_atomic(const std::filesystem::path& path, std::string_view contents);
/// Throws IoError unless `path` is absent or a regular file (not a directory, a device such as
/// /dev/full, a FIFO or a symbolic link, which a rename would replace). `what` names it in the message
/// (a flag).
void check_regular_or_absent(const std::filesystem::path& path, const std::string& what);
/// check_regular_or_absent, and `path`'s directory exists: `path` can be replaced by a regular file.
void check_replaceable(const std::filesystem::path& path, const std::string& what);

/// One file written in two steps, for a file that goes with an output set but lies outside its
/// directory: stage() writes `<path>.tmp.<pid>` (the set not yet published), publish() renames it into
/// place (after the set's commit). Destroyed unpublished, it removes its temporary. Throws IoError.
class StagedFile {
 public:
  explicit StagedFile(std::filesystem::path path);
  ~StagedFile();
  StagedFile(const StagedFile&) = delete;
  StagedFile& operator=(const StagedFile&) = delete;
  void stage(std::string_view contents);
  void publish();

 private:
  std::filesystem::path path_, tmp_;
  bool staged_ = false;
};
/// Creates `dir` and its parents if needed. Throws IoError.
void ensure_directory(const std::filesystem::path& dir);

/// The lock an output set or tree holds: an exclusive flock on its directory and a shared one on every
/// directory above it, so that while one run writes to DIR no other run writes to DIR, inside it or
/// above it (a run on an ancestor would replace or remove what this one writes). The directories above
/// that this process itself holds are skipped (`run`'s stages write below its own staging directory).
/// Throws IoError naming the directory and, where the conflict is above it, the directory that holds it.
class TreeLock {
 public:
  explicit TreeLock(const std::filesystem::path& dir);
  ~TreeLock();
  TreeLock(const TreeLock&) = delete;
  TreeLock& operator=(const TreeLock&) = delete;
  void release();

 private:
  std::vector<int> fds_;          // the directory's own first, then those above it
  std::filesystem::path held_;    // its canonical path, registered as this process's while held
};

/// FNV-1a (64 bit)'s starting state (fnv1a64_update).
inline constexpr std::uint64_t kFnv1a64Basis = 0xcbf29ce484222325ULL;

/// A command's output files, published together. The constructor creates `dir` and takes the tree lock
/// on it (TreeLock), so a second run on the same `--out`, inside it or above it fails at once with an
/// IoError instead of interleaving its files with this one's. `add` writes a file to a temporary name beside
/// its target; `commit` renames every staged file into place and deletes the files marked `remove` (those an
/// earlier run left that this one does not write), with SIGINT and SIGTERM held back meanwhile. A set that
/// is not committed, because a write failed or the command stopped, removes its temporaries: the directory
/// keeps the files it had (a directory the set created is removed again if it stayed empty). Taking the
/// lock also removes the temporaries (`NAME.tmp.PID`) that a writer killed before its renames left there,
/// where that process no longer runs. `commit` also writes `manifest.json`, renamed last: the set's id and
/// every file's checksum (kept for the files of an earlier set there that this one neither writes nor
/// removes), so that the files two runs mixed (a kill -9 in the middle of `commit`) are refused by the
/// readers that call `check_in_set`.
class OutputSet {
 public:
  explicit OutputSet(std::filesystem::path dir);
  ~OutputSet();
  OutputSet(const OutputSet&) = delete;
  OutputSet& operator=(const OutputSet&) = delete;
  /// Stages `name`; adding a name again replaces what was staged under it (and cancels a `remove`).
  void add(const std::string& name, std::string_view contents);
  void remove(const std::string& name);
  /// The contents staged under `name` by `add` (IoError if none), for a command that adds to a file a
  /// library function staged (plan.json).
  [[nodiscard]] std::string staged(const std::string& name) const;
  /// Opens `name` to be written piece by piece (a table streamed row by row as its rows come, so it is never
  /// held whole): staged like `add`'s files, buffered, published by `commit`. Returns the handle for `append`.
  std::size_t open(const std::string& name);
  void append(std::size_t stream, std::string_view data);
  void commit();
  [[nodiscard]] const std::filesystem::path& dir() const { return dir_; }

 private:
  struct Stream {
    std::string name;
    std::filesystem::path tmp;
    int fd = -1;
    std::string buffer;
    std::uint64_t fnv = kFnv1a64Basis;  // FNV-1a of what was appended
  };
  void write_manifest();
  void flush(Stream& f);
  void remove_temporaries() const;

  std::filesystem::path dir_;
  std::filesystem::path created_;  // the topmost directory it created (empty: none): an abandoned set removes those, if empty
  TreeLock lock_;
  std::vector<std::pair<std::filesystem::path, std::filesystem::path>> staged_;  // temporary, target
  std::vector<std::pair<std::string, std::string>> checksums_;  // file name, FNV-1a hex, of add's files
  std::vector<std::filesystem::path> removals_;
  std::vector<Stream> streams_;
  bool committed_ = false;
};

/// A command's output tree, built whole in a staging directory and published into `dir` at once: for
/// commands whose outputs are directories of their own (`run`: plan/, track-*/, report/, ...) or files
/// another program writes (`report`: gnuplot's figures). The constructor creates and locks `dir` as
/// OutputSet does and makes the staging directory `dir/.staging.PID`; the command writes below `staging()`.
/// `commit` moves every entry of the staging directory to the same name in `dir` (an entry already there
/// is replaced whole) and deletes the entries marked `remove` that this run did not write, with SIGINT and
/// SIGTERM held back. A tree that is not committed removes its staging directory: `dir` keeps what it had.
class OutputTree {
 public:
  explicit OutputTree(std::filesystem::path dir);
  ~OutputTree();
  OutputTree(const OutputTree&) = delete;
  OutputTree& operator=(const OutputTree&) = delete;
  [[nodiscard]] const std::filesystem::path& staging() const { return staging_; }
  [[nodiscard]] const std::filesystem::path& dir() const { return dir_; }
  void remove(const std::string& name);
  void commit();

 private:
  std::filesystem::path dir_, staging_;
  std::filesystem::path created_;  // likewise
  TreeLock lock_;
  std::vector<std::string> removals_;
  bool committed_ = false;
};

/// FNV-1a (64 bit) of `bytes` as 16 hex digits: the checksum that ties plan.json to its trajectory file.
std::string fnv1a64_hex(std::string_view bytes);
/// The same piece by piece: start from kFnv1a64Basis, update with each piece, format the state.
std::uint64_t fnv1a64_update(std::uint64_t state, std::string_view bytes);
std::string fnv1a64_state_hex(std::uint64_t state);

/// The name of the manifest an OutputSet writes beside its files.
inline constexpr const char* kManifestName = "manifest.json";
/// Checks `contents`, read from `file`, against the manifest.json beside it: throws InputError (naming
/// the file, the set and the cause) when the manifest lists the file with another checksum, or the
/// manifest cannot be read. A directory without a manifest (files from before it, or made by hand) and a
/// file the manifest does not list pass.
void check_in_set(const std::filesystem::path& file, std::string_view contents);

/// Checks the output tree `dir` against the manifest OutputTree::commit writes (a manifest.json with a
/// "sets" object), for the entries the caller reads (`reads(name)`): throws InputError (naming the entry,
/// the manifest and the tree's set) when one the manifest lists is missing or holds another set (its own
/// manifest's set id differs), or one that exists is not listed (an earlier run's, that a killed run did
/// not remove). A directory without a tree's manifest passes.
void check_tree(const std::filesystem::path& dir, const std::function<bool(const std::string&)>& reads);

/// A column-major-by-row table of doubles with named columns ("t_s", "x_m", ...).
class Table {
 public:
  explicit Table(std::vector<std::string> columns) : columns_(std::move(columns)) {}
  void add_row(const std::vector<double>& row);
  template <typename Vec>
  void add_row_from(const Vec& v) {
    add_row(std::vector<double>(v.data(), v.data() + v.size()));
  }
  [[nodiscard]] std::size_t rows() const { return columns_.empty() ? 0 : data_.size() / columns_.size(); }
  [[nodiscard]] const std::vector<std::string>& columns() const { return columns_; }
  [[nodiscard]] double at(std::size_t row, std::size_t col) const { return data_[row * columns_.size() + col]; }
  [[nodiscard]] std::string to_csv() const;

 private:
  std::vector<std::string> columns_;
  std::vector<double> data_;
};

/// The CSV header line of `columns`, and one row appended to `out` (as Table::to_csv writes them), for
/// tables streamed row by row.
std::string csv_header(const std::vector<std::string>& columns);
void append_csv_row(std::string& out, const double* row, std::size_t n);

/// Reads a CSV with a header row; every field must be a finite number. Throws InputError naming
/// file:line and the column.
Table read_csv(const std::string& path);

/// Every input file is read whole, but at most this many bytes: a larger file, or a device that never
/// ends (/dev/zero), is an InputError naming the file and the limit (it read until out of memory before).
/// A CSV quadjoule writes has at most this many rows (plan --csv-dt with --tf, sim --dt with
/// --record-period, track's Ts over the flight): a plan.csv row is about 400 bytes, so 1,000,000 rows are
/// 0.4 GB of text.
inline constexpr double kMaxCsvRows = 1e6;
inline constexpr std::size_t kMaxInputBytes = std::size_t{256} << 20;
std::string read_text_file(const std::string& path, std::size_t max_bytes = kMaxInputBytes);
/// JSON input nests at most this deep (a plan file nested 100,000 deep overflowed the parser's stack).
inline constexpr int kMaxJsonDepth = 64;
/// Throws InputError naming `origin` when `text` nests deeper than `max_depth` (strings are skipped).
void check_json_depth(std::string_view text, const std::string& origin, int max_depth = kMaxJsonDepth);
/// JSON input, depth-checked, parsed; malformed text is an InputError "ORIGIN: not valid JSON: ...".
nlohmann::json parse_json(std::string_view text, const std::string& origin);
/// The same for a whole file, read with read_text_file's cap.
nlohmann::json read_json_file(const std::string& path);
/// Same, from CSV text; `origin` names the text in messages.
Table parse_csv(std::string_view text, const std::string& origin);

}  // namespace quadjoule
