#pragma once
// The whole bake in one call, for every front end (the CLI today; batch runs and bindings later), modelled on
// gltfpack's gltfpack(input, output, report, settings):
//
//   load (io) -> sanitize, place the grid (core) -> set up triangles (core) -> voxelize (gpu, or the CPU
//   reference in core) -> metadata, write (io)
//
// The option rules, the checks made before any work (output format, never overwriting an input, an output
// that can be written), the Vulkan context made while the mesh loads, the metadata every output carries and
// the run's statistics all live here, so a caller cannot skip them.
#include "core/settings.h"
#include "core/mesh.h"

#include <cstdint>
#include <exception>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace vox::bake
{

struct Hooks
{
    // GPU tiles drawn so far and in all, after each tile (empty: silent).
    std::function<void(uint32_t done, uint32_t total)> tileProgress;
    // Tests: an upper bound on a GPU tile's side in voxels (0: as large as the device allows), to make small
    // grids tile.
    int maxTileDim = 0;
};

struct Result
{
    Format format = Format::Vdb;
    GridSpec grid;
    uint64_t occupied = 0;
    uint64_t bricks = 0; // 8^3 bricks holding a voxel = OpenVDB leaf nodes
    SanitizeStats sanitize;
    uint64_t outsideBounds = 0;     // triangles outside --bounds, skipped
    uint64_t skippedPrimitives = 0; // points and lines the loaders skipped
    std::string mode;               // the mode that ran ("reference" for the CPU voxelizer)
    uint32_t samples = 1;
    std::string device; // empty for the reference
    uint64_t tiles = 0;
    uint32_t tilesDrawn = 0;
    int smallTriangleArea = 0;   // hybrid threshold used
    uint64_t computeEntries = 0; // (tile, triangle) pairs of the compute pass
    uint64_t rasterEntries = 0;  // (tile, triangle) pairs of the rasterizer
    std::string attributesOn;    // where the attributes were computed ("cpu"); empty without --attributes
    std::string fillOn;          // where --fill solid's interior or --sdf's distances were computed ("cpu"); else empty
    uint64_t sdfActive = 0;      // --sdf: band voxels (active in the level set)
    std::string sdfOn;           // --sdf: where the band's distances were computed ("gpu" or "cpu")
    // Milliseconds per stage, in pipeline order: load, setup, startup (startup_context, startup_pipelines), bin,
    // upload, voxelize, gpu, readback, write, total. GPU stages are absent for the reference.
    std::vector<std::pair<std::string, double>> ms;
    // What the run warned about (also logged), in order.
    std::vector<std::string> warnings;
};

// The option rules: throws UsageError naming the options that do not combine (--reference with a GPU mode or
// --small-triangles, --small-triangles or --surface thin with none/msaa, no input, no output, --sdf out of range or
// with --fill solid, --attributes or a GPU option, --fill solid with --attributes).
void validate(const Settings& settings);

// The output's format: Settings::format, else from the output's extension. Throws UsageError.
Format outputFormat(const Settings& settings);

// Runs the bake. Throws the core/error.h types with their exit codes: UsageError (bad or clashing options, an
// output that is an input), IoError, InputError, UnsupportedError, RuntimeError, CancelledError (a signal
// during the run). On any throw no output file is left behind or changed.
Result bake(const Settings& settings, const Hooks& hooks = {});

// What a caught exception means to the user, as cli::run reports it: a vox::Error's exit code and message, 128 +
// the signal for a CancelledError, 5 "out of host memory" for std::bad_alloc, 4 for any other exception.
struct Failure
{
    int exitCode = 0;
    std::string message;
};
Failure describeFailure(std::exception_ptr error);

// The --stats json document (pretty-printed, one trailing newline).
std::string statsJson(const Settings& settings, const Result& result);

} // namespace vox::bake
