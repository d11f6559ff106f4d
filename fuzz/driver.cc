// A seeded, coverage-guided mutation driver for the fuzz targets where clang's libFuzzer is not
// installed (Debian 12 without clang and libclang-rt-14-dev; fuzz/README.md). It calls the target's
// LLVMFuzzerTestOneInput, the libFuzzer interface, so a target builds unchanged with either.
//
//   fuzz_TARGET [--seconds N] [--iterations N] [--seed S] [--max-len BYTES] [--timeout S] CORPUS...
//
// Every corpus file runs first, then mutations of the inputs kept so far (bit flips, interesting
// numbers and tokens, insertions, deletions, copies, splices). Coverage: the parser code is built
// with GCC's -fsanitize-coverage=trace-pc; an input reaching a new edge (a pair of consecutive
// blocks, with libFuzzer's hit-count buckets) is kept.
// A crash (sanitizer report, abort, uncaught exception, signal) or an input running longer than
// --timeout seconds writes the input to crash-TARGET-PID or timeout-TARGET-PID in the current
// folder, and the driver exits non-zero.
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);
extern "C" void __sanitizer_set_death_callback(void (*callback)(void));

namespace {

constexpr size_t kMapSize = 1 << 20;
unsigned char g_coverage[kMapSize];  // hit counts of the current input
uint32_t g_touched[kMapSize];        // the indices of g_coverage it set, g_touched_count of them
size_t g_touched_count = 0;
unsigned char g_seen[kMapSize];  // buckets ever seen
uintptr_t g_previous_block = 0;
bool g_tracing = false;

// The current input, kept where signal handlers can write it.
std::vector<uint8_t> g_input;
char g_crash_path[256];
char g_timeout_path[256];

void WriteInput(const char* path) {
  FILE* file = std::fopen(path, "wb");
  if (file == nullptr) return;
  std::fwrite(g_input.data(), 1, g_input.size(), file);
  std::fclose(file);
  std::fprintf(stderr, "fuzz driver: input (%zu bytes) written to %s\n", g_input.size(), path);
}

void OnDeath() { WriteInput(g_crash_path); }

void OnSignal(int signal) {
  WriteInput(signal == SIGALRM ? g_timeout_path : g_crash_path);
  if (signal == SIGALRM) {
    std::fprintf(stderr, "fuzz driver: an input ran longer than the timeout\n");
    _exit(3);
  }
  ::signal(signal, SIG_DFL);
  ::raise(signal);
}

void OnTerminate() {
  std::fprintf(stderr, "fuzz driver: uncaught exception\n");
  WriteInput(g_crash_path);
  std::abort();
}

// The 8-bit bucket of a hit count, as libFuzzer counts them.
unsigned char Bucket(unsigned char count) {
  if (count >= 128) return 128;
  if (count >= 32) return 64;
  if (count >= 16) return 32;
  if (count >= 8) return 16;
  if (count >= 4) return 8;
  if (count == 3) return 4;
  return count;
}

// Runs one input; true when it reached new coverage.
bool Run(const std::vector<uint8_t>& input) {
  g_input = input;
  g_previous_block = 0;
  g_tracing = true;
  LLVMFuzzerTestOneInput(g_input.data(), g_input.size());
  g_tracing = false;
  bool fresh = false;
  for (size_t k = 0; k < g_touched_count; ++k) {
    const uint32_t i = g_touched[k];
    const unsigned char bucket = Bucket(g_coverage[i]);
    if ((g_seen[i] & bucket) == 0) {
      g_seen[i] |= bucket;
      fresh = true;
    }
    g_coverage[i] = 0;
  }
  g_touched_count = 0;
  return fresh;
}

const char* const kTokens[] = {"1e999",
                               "-1e999",
                               "1e-999",
                               "nan",
                               "inf",
                               "-",
                               "-0",
                               "0",
                               "1",
                               "-1",
                               "2147483647",
                               "2147483648",
                               "-2147483649",
                               "4294967296",
                               "9223372036854775807",
                               "18446744073709551616",
                               "0.5",
                               "-0.5",
                               "1e308",
                               "null",
                               "true",
                               "false",
                               "\"\"",
                               "[]",
                               "{}",
                               "[",
                               "]",
                               "{",
                               "}",
                               ",",
                               ":",
                               "\"",
                               "\\u0000",
                               "\n",
                               " ",
                               "#",
                               ".png",
                               "../",
                               "/",
                               "x",
                               "checkerboard",
                               "charuco",
                               "circles",
                               "acircles",
                               "DICT_4X4_50",
                               "DICT_6X6_250",
                               "65536",
                               "100000",
                               "1e6"};

class Mutator {
 public:
  Mutator(uint64_t seed, size_t max_len) : random_(seed), max_len_(max_len) {}

  std::vector<uint8_t> Mutate(const std::vector<uint8_t>& base,
                              const std::vector<std::vector<uint8_t>>& pool) {
    std::vector<uint8_t> out = base;
    const int rounds = 1 + static_cast<int>(Below(4));
    for (int r = 0; r < rounds; ++r) MutateOnce(&out, pool);
    if (out.size() > max_len_) out.resize(max_len_);
    return out;
  }

  size_t Below(size_t n) {
    return n == 0 ? 0 : std::uniform_int_distribution<size_t>(0, n - 1)(random_);
  }

 private:
  void MutateOnce(std::vector<uint8_t>* out, const std::vector<std::vector<uint8_t>>& pool) {
    std::vector<uint8_t>& v = *out;
    const size_t at = Below(v.size() + 1);
    switch (Below(9)) {
      case 0:  // flip a bit
        if (!v.empty()) v[Below(v.size())] ^= static_cast<uint8_t>(1u << Below(8));
        break;
      case 1:  // a random byte
        if (!v.empty()) v[Below(v.size())] = static_cast<uint8_t>(Below(256));
        break;
      case 2: {  // insert a token
        const std::string token = kTokens[Below(std::size(kTokens))];
        v.insert(v.begin() + at, token.begin(), token.end());
        break;
      }
      case 3: {  // replace a run of digits (or any few bytes) by a token
        if (v.empty()) break;
        size_t begin = Below(v.size()), end = begin;
        while (end < v.size() && end - begin < 24 &&
               (std::isdigit(v[end]) || v[end] == '.' || v[end] == 'e' || v[end] == '-'))
          ++end;
        if (end == begin) end = std::min(v.size(), begin + 1 + Below(4));
        const std::string token = kTokens[Below(std::size(kTokens))];
        v.erase(v.begin() + begin, v.begin() + end);
        v.insert(v.begin() + begin, token.begin(), token.end());
        break;
      }
      case 4: {  // delete a range
        if (v.empty()) break;
        const size_t begin = Below(v.size());
        const size_t length = 1 + Below(std::min<size_t>(v.size() - begin, 64));
        v.erase(v.begin() + begin, v.begin() + begin + length);
        break;
      }
      case 5: {  // duplicate a range
        if (v.empty()) break;
        const size_t begin = Below(v.size());
        const size_t length = 1 + Below(std::min<size_t>(v.size() - begin, 256));
        const std::vector<uint8_t> piece(v.begin() + begin, v.begin() + begin + length);
        v.insert(v.begin() + at, piece.begin(), piece.end());
        break;
      }
      case 6: {  // splice in a piece of another input
        const std::vector<uint8_t>& other = pool[Below(pool.size())];
        if (other.empty()) break;
        const size_t begin = Below(other.size());
        const size_t length = 1 + Below(std::min<size_t>(other.size() - begin, 256));
        v.insert(v.begin() + at, other.begin() + begin, other.begin() + begin + length);
        break;
      }
      case 7:  // truncate
        v.resize(Below(v.size() + 1));
        break;
      default: {  // an interesting byte
        static const uint8_t kBytes[] = {0, 1, 0x7f, 0x80, 0xff, '"', '\\', '\n', ' ', '0', '9'};
        if (!v.empty()) v[Below(v.size())] = kBytes[Below(std::size(kBytes))];
        break;
      }
    }
  }

  std::mt19937_64 random_;
  size_t max_len_;
};

std::vector<uint8_t> ReadWhole(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

int Usage(const char* program) {
  std::fprintf(
      stderr,
      "usage: %s [--seconds N] [--iterations N] [--seed S] [--max-len BYTES] [--timeout S] "
      "CORPUS_DIR_OR_FILE...\n",
      program);
  return 2;
}

}  // namespace

// GCC's -fsanitize-coverage=trace-pc calls this at every basic block of the instrumented code.
extern "C" void __sanitizer_cov_trace_pc() {
  if (!g_tracing) return;
  // Edges as AFL counts them: this block with the one before it.
  const uintptr_t block = reinterpret_cast<uintptr_t>(__builtin_return_address(0));
  const uintptr_t hashed = (block ^ (block >> 16)) * 0x9E3779B97F4A7C15ull;
  const size_t index = ((hashed >> 20) ^ g_previous_block) % kMapSize;
  g_previous_block = (hashed >> 21) % kMapSize;
  if (g_coverage[index] == 0) g_touched[g_touched_count++] = static_cast<uint32_t>(index);
  if (g_coverage[index] < 255) ++g_coverage[index];
}

int main(int argc, char** argv) {
  double seconds = 60;
  uint64_t iterations = 0;  // 0: bounded by --seconds only
  uint64_t seed = 1;
  size_t max_len = 1 << 16;
  unsigned timeout = 10;
  std::vector<std::filesystem::path> corpus_paths;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto next = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    const char* value = nullptr;
    if (arg == "--seconds" && (value = next()))
      seconds = std::atof(value);
    else if (arg == "--iterations" && (value = next()))
      iterations = std::strtoull(value, nullptr, 10);
    else if (arg == "--seed" && (value = next()))
      seed = std::strtoull(value, nullptr, 10);
    else if (arg == "--max-len" && (value = next()))
      max_len = std::strtoull(value, nullptr, 10);
    else if (arg == "--timeout" && (value = next()))
      timeout = static_cast<unsigned>(std::atoi(value));
    else if (arg.starts_with("--"))
      return Usage(argv[0]);
    else
      corpus_paths.push_back(arg);
  }
  if (corpus_paths.empty()) return Usage(argv[0]);
  const std::string name = std::filesystem::path(argv[0]).filename().string();
  std::snprintf(g_crash_path, sizeof g_crash_path, "crash-%s-%d", name.c_str(), ::getpid());
  std::snprintf(g_timeout_path, sizeof g_timeout_path, "timeout-%s-%d", name.c_str(), ::getpid());
  __sanitizer_set_death_callback(OnDeath);
  std::set_terminate(OnTerminate);
  for (int signal : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT, SIGALRM}) ::signal(signal, OnSignal);

  std::vector<std::vector<uint8_t>> pool;
  for (const auto& path : corpus_paths) {
    std::vector<std::filesystem::path> files;
    if (std::filesystem::is_directory(path)) {
      for (const auto& entry : std::filesystem::directory_iterator(path))
        if (entry.is_regular_file()) files.push_back(entry.path());
    } else {
      files.push_back(path);
    }
    std::sort(files.begin(), files.end());
    for (const auto& file : files) pool.push_back(ReadWhole(file));
  }
  if (pool.empty()) pool.emplace_back();
  const auto start = std::chrono::steady_clock::now();
  for (const auto& input : pool) {
    ::alarm(timeout);
    Run(input);
  }
  const size_t seeds = pool.size();
  Mutator mutator(seed, max_len);
  uint64_t runs = 0;
  double elapsed = 0;
  for (;; ++runs) {
    if (iterations > 0 && runs >= iterations) break;
    if ((runs & 63) == 0) {
      elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (iterations == 0 && elapsed >= seconds) break;
    }
    std::vector<uint8_t> input = mutator.Mutate(pool[mutator.Below(pool.size())], pool);
    ::alarm(timeout);
    if (Run(input)) pool.push_back(std::move(input));
  }
  ::alarm(0);
  elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::fprintf(stderr,
               "fuzz driver: %s: %llu runs in %.0f s, %zu seeds, %zu inputs kept, no crash\n",
               name.c_str(), static_cast<unsigned long long>(runs), elapsed, seeds, pool.size());
  return 0;
}
