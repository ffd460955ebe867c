#pragma once
// The contract every fuzz target checks: a reader either accepts its input or rejects it with one
// InputError whose message is one printable line starting with the input's name (file:line: key: ...).
// Any other exception, a malformed message, or an accepted value that breaks a documented invariant is a
// bug; it is printed and turned into an abort so that libFuzzer keeps the input as a crash.
// QUADJOULE_FUZZ_VERBOSE=1 prints each rejection (for replaying a corpus: fuzz_TARGET FILE...).

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <string_view>
#include <typeinfo>

#include "quadjoule/io/error.hpp"

namespace qjfuzz {

[[noreturn]] inline void bug(const std::string& what) {
  std::fprintf(stderr, "\nquadjoule fuzz: %s\n", what.c_str());
  std::abort();
}

/// Checks something the reader promises about what it accepted.
inline void require(bool ok, const char* what) {
  if (!ok) bug(std::string("accepted input breaks: ") + what);
}

inline void check_message(std::string_view origin, std::string_view message) {
  if (message.substr(0, origin.size()) != origin)
    bug("InputError does not start with the input's name: " + std::string(message));
  for (const char c : message)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
      bug("InputError is not one printable line: " + std::string(message));
}

/// Runs `read`; an InputError with a well-formed message is the expected rejection.
template <typename Read>
void reader_contract(std::string_view origin, Read&& read) {
  try {
    read();
  } catch (const quadjoule::InputError& e) {
    check_message(origin, e.what());
    static const bool verbose = std::getenv("QUADJOULE_FUZZ_VERBOSE") != nullptr;
    if (verbose) std::fprintf(stderr, "rejected: %s\n", e.what());
  } catch (const std::exception& e) {
    bug(std::string("escaped ") + typeid(e).name() + ": " + e.what());
  } catch (...) {
    bug("a non-std exception escaped");
  }
}

inline std::string text_of(const unsigned char* data, std::size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

}  // namespace qjfuzz
