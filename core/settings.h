#pragma once
// Every option of a run, as one plain struct with defaults; the CLI fills it, the libraries read it.
#include "core/budget.h"
#include "core/grid.h"

#include <optional>
#include <string>
#include <vector>

namespace vox
{

enum class Mode
{
    None, // plain rasterization: one voxel per covered pixel centre (crack-prone baseline)
    Msaa, // MSAA coverage, approximate
    Edge, // conservative by edge expansion + exact per-voxel tests (Schwarz & Seidel 2010)
    Hw,   // VK_EXT_conservative_rasterization + the same exact per-voxel tests
    Auto, // Hw where the device has it, else Edge
};

enum class Surface
{
    Conservative, // 26-separating: every voxel the triangle touches
    Thin,         // 6-separating
};

// What of the mesh the voxels hold (--fill, core/solid.h).
enum class Fill
{
    Surface, // the surface voxels of the mode
    Solid,   // the surface voxels and every voxel whose centre is inside (core/solid.h's rule)
};

enum class Format
{
    Vdb,
    Raw, // .raw + .nhdr
    Ply,
    Binvox, // Min's .binvox (io/binvox_io.cpp)
    Vox,    // MagicaVoxel .vox (io/vox_io.cpp)
    Nvdb,   // NanoVDB .nvdb (io/nvdb_io.cpp)
};

// Shortest text that reads back as the same double (std::to_chars: locale-independent, 0.1 not
// 0.10000000000000001); what every output's grid metadata, --stats and `info` print.
std::string shortestText(double v);

const char* toString(Mode m);

enum class AttributeDevice
{
    Auto,
    Gpu,
    Cpu,
};
const char* toString(Surface s);
const char* toString(Format f);
const char* toString(Fill f);

struct Settings
{
    std::vector<std::string> inputs;
    std::string output;
    std::optional<Format> format; // else from the output extension
    GridRequest grid;
    Mode mode = Mode::Auto;
    Surface surface = Surface::Conservative;
    bool reference = false;      // exact CPU voxelizer, no Vulkan
    std::string device;          // index or name substring; empty = first discrete GPU, else first device
    bool validation = false;     // enable the Khronos validation layer (tests)
    // Hybrid pipeline threshold in pixels (gpu::GpuOptions::smallTriangleArea); empty = the device's default.
    std::optional<int> smallTriangleArea;
    uint64_t maxRawBytes = uint64_t(4) << 30;
    // Limits for meshes from anywhere (io::LoadOptions, core/budget.h; README "Inputs"): folders besides an input's
    // own that the files it names may come from, the bytes one input may make us read, the triangles it may
    // declare, and the occupied voxels a run may estimate before voxelizing.
    std::vector<std::string> allowedDirs;
    uint64_t maxInputBytes = kDefaultMaxInputBytes;
    uint64_t maxTriangles = kDefaultMaxTriangles;
    uint64_t maxVoxels = kDefaultMaxVoxels;
    // Surface attributes to bake (core/attributes.h AttributeBits, --attributes); 0: occupancy only, the outputs
    // byte-identical to a build without attributes.
    uint32_t attributes = 0;
    // A texture that cannot be decoded (KTX2/Basis, WebP, a corrupt PNG) is ignored with a warning instead of
    // failing the run with exit 5 (--ignore-bad-textures).
    bool ignoreBadTextures = false;
    // Where --attributes are computed (--attributes-on): Auto = the GPU attribute pass on a GPU, the CPU rule on a CPU
    // device such as lavapipe (where it runs ~50x faster than the pass's shader, on the same cores) and with
    // --reference; Gpu = the pass, or an UnsupportedError where the device or the data cannot take it; Cpu = the rule.
    // Both give the same attributes.
    AttributeDevice attributesOn = AttributeDevice::Auto;
    Fill fill = Fill::Surface;
    // --sdf HALF_WIDTH: write a narrow-band signed distance field (core/distance.h) of this half width in voxels instead
    // of occupancy.
    std::optional<double> sdfHalfWidth;
    // Where --sdf's distances are computed (--sdf-on): Cpu, or Gpu = the GPU distance pass, or an UnsupportedError
    // where the device cannot take it (Auto is not offered: it would be Cpu today). The inside rule runs on the CPU
    // either way.
    AttributeDevice sdfOn = AttributeDevice::Cpu;
    // With --attributes color: every voxel's colour is replaced by the nearest of at most 255 colours taken from the
    // inputs' texture texels (a median cut of them that keeps member colours), so an indexed output (.vox) holds only
    // colours the textures have (--palette-from-textures; core/palette.h texelPalette).
    bool paletteFromTextures = false;
};

// Key/value metadata stored in every output (text formats keep this order; .vdb reads back sorted by key).
struct Metadata
{
    std::vector<std::pair<std::string, std::string>> entries;
    void set(const std::string& key, const std::string& value);
    const std::string* find(const std::string& key) const;
};

} // namespace vox
