#pragma once
// Many assets through one device (README "Batch"): loader threads -> the GPU worker -> writer threads, with at most
// `queueDepth` assets between being taken from the manifest and being reported, so memory is bounded by the queue
// depth, not by the manifest. One Vulkan context and one pool of pipelines serve every asset; each asset runs the
// stages of bake::bake (bake/stages.h), so its output has the bytes of a single run with the same settings. A bad
// asset fails alone with its exit code in the report.
#include "bake/bake.h"

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace vox::bake
{

// One asset: its settings, or why its manifest line could not become settings.
struct BatchAsset
{
    uint64_t index = 0; // position in the manifest: 0-based among its non-blank lines (the --shard numbering)
    Settings settings;
    std::optional<Failure> refused; // the line was refused (bad JSON, an option the CLI rejects): reported as failed
};

// What a previous report says was made (--resume): by output path.
struct ResumeRecord
{
    std::string optionsDigest, inputDigest, digest;
};
using ResumeRecords = std::map<std::string, ResumeRecord>;

struct BatchOptions
{
    unsigned queueDepth = 4;               // assets admitted and not yet reported, at most (>= 1)
    unsigned loaders = 1;                  // loader threads
    unsigned writers = 1;                  // writer threads
    const ResumeRecords* resume = nullptr; // skip assets these record as made with the same options and inputs
    // Options the GPU context is made with before the first asset arrives (the batch's defaults); empty: made
    // when the first GPU asset needs it.
    std::optional<Settings> warmDevice;
};

struct BatchSummary
{
    uint64_t assets = 0, ok = 0, failed = 0, skipped = 0, cancelled = 0;
    uint64_t maxInFlight = 0; // most assets admitted and not yet reported at one time (<= queueDepth)
    int signal = 0;           // the signal that stopped the batch, or 0
    int exitCode = 0;         // 0 all ok or skipped, 6 some failed, 128 + signal when stopped
};

// Takes assets from `next` (nullopt: no more) in order, runs them, and calls `report` with each asset's report line
// (one JSON object, no newline) in the order taken, as soon as it and those before it are done, then with the
// summary line. Holds a CancelScope: after a first SIGINT/SIGTERM/SIGHUP no further asset is taken, the one being
// voxelized and those waiting for the GPU are abandoned ("cancelled"), those voxelized are written; nothing partial
// is left. `next` and `report` are called from the batch's threads, one call at a time.
BatchSummary runBatch(const std::function<std::optional<BatchAsset>()>& next, const BatchOptions& options,
                      const std::function<void(const std::string&)>& report);

// A manifest line, JSON (README "Batch"): "input" (a path or an array of paths), "output", and options by their long
// names with JSON values. Throws UsageError naming what is wrong.
struct ManifestValue
{
    bool isBool = false;
    bool boolean = false;
    std::vector<std::string> values; // numbers as their shortest text, arrays element by element
};
struct ManifestEntry
{
    std::vector<std::string> inputs;
    std::string output;
    std::vector<std::pair<std::string, ManifestValue>> options; // in the line's order
};
ManifestEntry parseManifestLine(std::string_view line);

// The records of the assets a report (of an earlier run) lists as "ok" or "skipped". A missing file holds none;
// lines that are not JSON (a run killed mid-line) are ignored. Throws IoError when the file exists but cannot be read.
ResumeRecords readResumeRecords(const std::string& reportPath);

} // namespace vox::bake
