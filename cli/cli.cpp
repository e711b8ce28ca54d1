#include "cli/cli.h"

#include "bake/bake.h"
#include "bake/batch.h"
#include "core/attribute_diff.h"
#include "core/attributes.h"
#include "core/cancel.h"
#include "core/distance.h"
#include "core/draw_plan.h"
#include "core/error.h"
#include "core/preview.h"
#include "core/printable.h"
#include "core/settings.h"
#include "gpu/context.h"
#include "gpu/voxelizer.h"
#include "io/png_io.h"
#include "io/voxel_io.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <clocale>
#include <cstdio>
#include <cstdlib>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <thread>

#include <glob.h>

#include <unistd.h>

namespace vox::cli
{

namespace
{
using Json = nlohmann::ordered_json;

// Metadata in key order, whatever the format keeps (.vdb reads back sorted, the text formats in write order),
// so the digests of one run's outputs are identical text.
std::vector<std::pair<std::string, std::string>> sortedMeta(const Metadata& m)
{
    auto e = m.entries;
    std::sort(e.begin(), e.end());
    return e;
}

std::string hex64(uint64_t v)
{
    char buf[32];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
    return buf;
}

const char* kExitCodes =
    "Exit codes:\n"
    "  0  success\n"
    "  1  usage error (bad option or option value)\n"
    "  2  I/O error (a file could not be read or written)\n"
    "  3  invalid input (malformed mesh, no usable triangles)\n"
    "  4  GPU or runtime error\n"
    "  5  not supported here (no Vulkan driver, mode missing on the device, out of memory, over a --max-* limit)\n"
    "  6  batch: some assets failed (each with its own code in the report)\n"
    "  7  compare: the outputs differ\n"
    "  128+N  stopped by signal N (SIGINT, SIGTERM, SIGHUP); nothing written\n";

const char* kExamples = "Examples:\n"
                        "  voxelize bunny.obj -r 256 -o bunny.vdb\n"
                        "  voxelize scene.glb props.obj --voxel-size 0.05 -o scene.nhdr\n"
                        "  voxelize lod0.gltf --bounds -1 -1 -1 1 1 1 -r 512 --conservative edge -o lod0.ply\n"
                        "  voxelize mesh.obj -r 128 --reference -o ref.vdb && voxelize mesh.obj -r 128 -o gpu.vdb &&\n"
                        "    voxelize compare ref.vdb gpu.vdb\n"
                        "  voxelize mesh.obj -r 128 -o out.vdb --stats json | jq .occupied\n"
                        "  voxelize info out.vdb --json\n"
                        "  voxelize bunny.obj -r 512 --fill solid -o solid.vdb\n"
                        "  voxelize bunny.obj -r 512 --sdf 3 -o bunny_sdf.vdb\n"
                        "  voxelize preview out.vox -o view.png --view iso --size 512\n"
                        "  voxelize batch assets.jsonl -r 128 --report report.jsonl [--resume] [--shard 0/4]\n";

void configureLogging(int verbosity)
{
    auto logger = spdlog::stderr_color_mt("voxelize");
    logger->set_pattern("voxelize: %^%l%$: %v");
    spdlog::set_default_logger(logger);
    spdlog::set_level(verbosity < 0 ? spdlog::level::err
                                    : (verbosity == 0 ? spdlog::level::warn
                                                      : (verbosity == 1 ? spdlog::level::info : spdlog::level::debug)));
}

// 'info' lists the materials with the most voxels, this many.
constexpr size_t kMaterialsShown = 8;

Json digestJson(const std::string& path, const io::VoxelFile& f)
{
    const GridSpec& g = f.set.grid();
    Json j;
    j["file"] = path;
    j["format"] = toString(f.format);
    j["dims"] = {g.dims[0], g.dims[1], g.dims[2]};
    j["origin"] = {g.origin[0], g.origin[1], g.origin[2]};
    j["voxel_size"] = g.voxelSize;
    j["occupied"] = f.set.count();
    Vec3i lo, hi;
    if (f.set.bbox(lo, hi))
        j["bbox"] = {{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}};
    else
        j["bbox"] = nullptr;
    j["hash"] = hex64(voxelHash(f.set));
    Json names = Json::array();
    for (const auto& [bit, name] : kAttributeNames)
        if (f.attrs.mask & bit)
            names.push_back(name);
    j["attributes"] = names;
    if (!f.attrs.empty())
    {
        const AttributeSummary s = summarize(f.attrs);
        if (f.attrs.mask & kAttrColor)
            j["color"] = {{"mean", {s.colorMean[0], s.colorMean[1], s.colorMean[2]}}, {"hash", hex64(s.colorHash)}};
        if (f.attrs.mask & kAttrNormal)
            j["normal"] = {{"zero", s.zeroNormals}, {"hash", hex64(s.normalHash)}};
        if (f.attrs.mask & kAttrMaterial)
        {
            Json counts = Json::array();
            for (size_t i = 0; i < s.materials.size() && i < kMaterialsShown; ++i)
                counts.push_back({s.materials[i].first, s.materials[i].second});
            j["material"] = {{"distinct", s.materials.size()}, {"counts", counts}, {"hash", hex64(s.materialHash)}};
        }
    }
    Json meta = Json::object();
    for (const auto& [k, v] : sortedMeta(f.meta))
        meta[k] = v;
    j["metadata"] = meta;
    return j;
}

int runInfo(const std::string& path, bool json)
{
    const io::VoxelFile f = io::readVoxels(path);
    const Json j = digestJson(path, f);
    if (json)
    {
        std::cout << j.dump(2) << "\n";
        return 0;
    }
    const GridSpec& g = f.set.grid();
    std::cout << "file: " << path << "\n"
              << "format: " << toString(f.format) << "\n"
              << "dims: " << g.dims[0] << " " << g.dims[1] << " " << g.dims[2] << "\n"
              << "origin: " << shortestText(g.origin[0]) << " " << shortestText(g.origin[1]) << " "
              << shortestText(g.origin[2]) << "\n"
              << "voxel_size: " << shortestText(g.voxelSize) << "\n"
              << "occupied: " << f.set.count() << "\n";
    if (j["bbox"].is_null())
        std::cout << "bbox: empty\n";
    else
        std::cout << "bbox: " << j["bbox"][0][0] << " " << j["bbox"][0][1] << " " << j["bbox"][0][2] << " .. "
                  << j["bbox"][1][0] << " " << j["bbox"][1][1] << " " << j["bbox"][1][2] << "\n";
    std::cout << "hash: " << j["hash"].get<std::string>() << "\n"
              << "attributes: " << attributeList(f.attrs.mask, ' ') << "\n";
    if (j.contains("color"))
        std::cout << "color_mean: " << shortestText(j["color"]["mean"][0]) << " " << shortestText(j["color"]["mean"][1])
                  << " " << shortestText(j["color"]["mean"][2]) << "\n"
                  << "color_hash: " << j["color"]["hash"].get<std::string>() << "\n";
    if (j.contains("normal"))
        std::cout << "normal_zero: " << j["normal"]["zero"] << "\n"
                  << "normal_hash: " << j["normal"]["hash"].get<std::string>() << "\n";
    if (j.contains("material"))
    {
        std::cout << "material_distinct: " << j["material"]["distinct"] << "\nmaterial_counts:";
        for (const Json& c : j["material"]["counts"])
            std::cout << " " << c[0] << ":" << c[1];
        std::cout << "\nmaterial_hash: " << j["material"]["hash"].get<std::string>() << "\n";
    }
    for (const auto& [k, v] : sortedMeta(f.meta))
        std::cout << "meta " << k << ": " << v << "\n";
    return 0;
}

// The attribute part of 'compare', on two files of one grid: the attributes each has, and for those both have the
// voxels beyond the tolerance. Returns the differing voxels of the worst attribute.
uint64_t compareAttributes(const io::VoxelFile& fa, const io::VoxelFile& fb, const AttributeTolerance& tolerance,
                           bool json, Json& j)
{
    const AttributeDiff d = diffAttributes(fa.set, fa.attrs, fb.set, fb.attrs, tolerance);
    Json a;
    a["a"] = attributeList(fa.attrs.mask, ' ');
    a["b"] = attributeList(fb.attrs.mask, ' ');
    a["compared"] = attributeList(d.compared, ' ');
    if (d.compared & kAttrColor)
    {
        a["color_differ"] = d.colorDiffer;
        a["color_max_steps"] = d.colorMaxSteps;
    }
    if (d.compared & kAttrNormal)
    {
        a["normal_differ"] = d.normalDiffer;
        a["normal_max_degrees"] = d.normalMaxDegrees;
    }
    if (d.compared & kAttrMaterial)
        a["material_differ"] = d.materialDiffer;
    j["attributes"] = a;
    if (!json)
        for (const auto& [key, value] : a.items())
            std::cout << "attributes_" << key << ": "
                      << (value.is_string()         ? value.get<std::string>()
                          : value.is_number_float() ? shortestText(value.get<double>())
                                                    : value.dump())
                      << "\n";
    return std::max({d.colorDiffer, d.normalDiffer, d.materialDiffer});
}

// The colour of each voxel of `f` in canonical order, as 8-bit sRGB (grey without colour).
std::function<Rgb8(uint64_t)> previewColors(const io::VoxelFile& f)
{
    if (!(f.attrs.mask & kAttrColor))
        return [](uint64_t) { return kPreviewGrey; };
    return [&f](uint64_t i)
    {
        const auto& c = f.attrs.color[i];
        return Rgb8{linearToSrgb8(c[0]), linearToSrgb8(c[1]), linearToSrgb8(c[2])};
    };
}

std::optional<PreviewView> previewView(const std::string& name)
{
    if (name == "x")
        return PreviewView::X;
    if (name == "y")
        return PreviewView::Y;
    if (name == "z")
        return PreviewView::Z;
    if (name == "iso")
        return PreviewView::Iso;
    return std::nullopt;
}

int runPreview(const std::string& path, const std::string& out, const std::string& view, int size)
{
    const io::VoxelFile f = io::readVoxels(path);
    io::writePng(out, renderPreview(f.set, previewColors(f), *previewView(view), size));
    return 0;
}

// Both files' voxels over A's grid: grey in both, red only in A, blue only in B (compare --diff-image).
void writeDiffImage(const std::string& out, const io::VoxelFile& fa, const io::VoxelFile& fb, const std::string& view,
                    int size)
{
    VoxelSet both(fa.set.grid());
    both.mutableBricks() = fa.set.bricks();
    both.mutableBricks().insert(both.mutableBricks().end(), fb.set.bricks().begin(), fb.set.bricks().end());
    both.canonicalize();
    std::vector<Rgb8> colors;
    colors.reserve(size_t(both.count()));
    both.forEach(
        [&](int x, int y, int z)
        {
            const bool inA = fa.set.contains(x, y, z), inB = fb.set.contains(x, y, z);
            colors.push_back(inA && inB ? kPreviewGrey : inA ? Rgb8{235, 64, 52} : Rgb8{52, 120, 235});
        });
    io::writePng(out, renderPreview(both, [&](uint64_t i) { return colors[i]; }, *previewView(view), size));
}

int runCompare(const std::string& a, const std::string& b, uint64_t maxDiff, const AttributeTolerance& tolerance,
               bool json, const std::string& diffImage, const std::string& view, int size)
{
    const io::VoxelFile fa = io::readVoxels(a);
    const io::VoxelFile fb = io::readVoxels(b);
    const GridSpec& ga = fa.set.grid();
    const GridSpec& gb = fb.set.grid();
    const bool sameGrid = ga.dims == gb.dims && ga.origin == gb.origin && ga.voxelSize == gb.voxelSize;
    Json j;
    j["a"] = a;
    j["b"] = b;
    j["same_grid"] = sameGrid;
    int code = 0;
    uint64_t attributesDiffer = 0;
    if (!sameGrid)
    {
        spdlog::error("{} and {} are on different grids (dims {}x{}x{} vs {}x{}x{}, voxel size {} vs {})", a, b,
                      ga.dims[0], ga.dims[1], ga.dims[2], gb.dims[0], gb.dims[1], gb.dims[2],
                      shortestText(ga.voxelSize), shortestText(gb.voxelSize));
        code = int(ExitCode::Differ);
    }
    else
    {
        const SetDiff d = diff(fa.set, fb.set);
        if (!diffImage.empty())
            writeDiffImage(diffImage, fa, fb, view, size);
        j["count_a"] = d.countA;
        j["count_b"] = d.countB;
        j["only_a"] = d.onlyA;
        j["only_b"] = d.onlyB;
        j["iou"] = d.iou();
        code = d.onlyA + d.onlyB > maxDiff ? int(ExitCode::Differ) : 0;
        if (!json)
            std::cout << "count_a: " << d.countA << "\ncount_b: " << d.countB << "\nonly_a: " << d.onlyA
                      << "\nonly_b: " << d.onlyB << "\niou: " << shortestText(d.iou()) << "\n";
        // Only where a file has attributes, so occupancy-only comparisons print what they always did.
        if (!fa.attrs.empty() || !fb.attrs.empty())
        {
            attributesDiffer = compareAttributes(fa, fb, tolerance, json, j);
            if (attributesDiffer > maxDiff)
                code = int(ExitCode::Differ);
        }
    }
    j["identical"] =
        code == 0 && attributesDiffer == 0 && j.value("only_a", uint64_t(1)) + j.value("only_b", uint64_t(1)) == 0;
    if (json)
        std::cout << j.dump(2) << "\n";
    return code;
}

int runListDevices()
{
    const auto devices = gpu::Context::enumerate();
    if (devices.empty())
    {
        std::cout << "no Vulkan devices\n";
        return 0;
    }
    for (const auto& d : devices)
    {
        std::cout << d.index << ": " << d.name << " (" << d.type << ", Vulkan " << d.apiVersion << ", " << d.driver
                  << ")\n"
                  << "   modes: " << gpu::availableModes(d) << "\n"
                  << "   no-attachment sample counts: mask 0x" << std::hex << d.noAttachmentSamples << std::dec
                  << ", max storage buffer range " << (d.maxStorageBufferRange >> 20) << " MiB, framebuffer "
                  << d.maxFramebufferSize << ", device-local memory " << (d.deviceLocalBytes >> 20) << " MiB\n";
    }
    return 0;
}

int runBake(const Settings& s, bool statsJson, bool progress)
{
    bake::Hooks hooks;
    // Long runs show tiles done on a terminal; pipes and logs stay quiet.
    if (progress)
        hooks.tileProgress = [](uint32_t done, uint32_t total)
        {
            if (total > 1)
                std::fprintf(stderr, "\rvoxelize: tile %u/%u%s", done, total, done == total ? "\n" : "");
        };
    const bake::Result r = bake::bake(s, hooks);
    if (statsJson)
        std::cout << bake::statsJson(s, r);
    return 0;
}

template <class E> std::map<std::string, E> enumMap(std::initializer_list<E> values)
{
    std::map<std::string, E> m;
    for (E v : values)
        m[toString(v)] = v;
    return m;
}
// Every option's value as parsed, before it becomes Settings.
struct Options
{
    Settings settings;
    std::string formatName, modeName = "auto", surfaceName = "conservative", statsName, attributesOnName = "auto",
                sdfOnName = "cpu";
    std::vector<double> bounds;
    std::vector<std::string> attributeNames;
    std::string fillName = "surface", sdfText;
    CLI::Option* sdf = nullptr;
    std::optional<int> resolution;
    std::optional<double> voxelSize;
    int quiet = 0, verbose = 0;
    bool listDevices = false;
    CLI::App* info = nullptr;
    std::string infoPath;
    bool infoJson = false;
    CLI::App* compare = nullptr;
    std::string cmpA, cmpB;
    uint64_t maxDiff = 0;
    AttributeTolerance tolerance;
    bool cmpJson = false;
    std::string diffImage;
    CLI::App* preview = nullptr;
    std::string previewPath, previewOut, view = "iso";
    int previewSize = 512;
};

// --view and --size, shared by preview and compare --diff-image.
void addPictureOptions(CLI::App* app, Options& o)
{
    app->add_option("--view", o.view, "Picture's view: x, y, z (orthographic along that axis) or iso (isometric)")
        ->check(CLI::IsMember({"x", "y", "z", "iso"}))
        ->capture_default_str();
    app->add_option("--size", o.previewSize, "Picture's width and height in pixels")
        ->check(CLI::Range(16, 8192))
        ->type_name("PX")
        ->capture_default_str();
}

// The names --attributes takes (kAttributeNames).
std::vector<std::string> attributeNameList()
{
    std::vector<std::string> names;
    for (const auto& [bit, name] : kAttributeNames)
        names.push_back(name);
    return names;
}

void addSubcommands(CLI::App& app, Options& o);

void addInputOutput(CLI::App& app, Settings& s)
{
    app.add_option("inputs", s.inputs,
                   "Input meshes (.obj, .gltf, .glb, .stl, .ply, .off); several give one grid of their union");
    app.add_option("-o,--output", s.output,
                   "Output file: .vdb, .nhdr or .raw (raw + NRRD header), .ply, .binvox, .vox (MagicaVoxel), .nvdb "
                   "(NanoVDB)");
}

// The options of one bake besides its inputs and output: the single-asset command line's, the batch's defaults and
// every manifest line's (README "Batch"), so all three are parsed and validated alike.
void addBakeOptions(CLI::App& app, Options& o)
{
    Settings& s = o.settings;
    app.add_option("--format", o.formatName, "Output format, overriding the extension")
        ->check(CLI::IsMember({"vdb", "raw", "ply", "binvox", "vox", "nvdb"}));
    auto* optRes = app.add_option("-r,--resolution", o.resolution,
                                  "Voxels along the longest axis of the bounds (default " +
                                      std::to_string(kDefaultResolution) + ")");
    auto* optSize = app.add_option("--voxel-size", o.voxelSize, "Voxel size in world units");
    optRes->excludes(optSize);
    app.add_option("--bounds", o.bounds, "Fixed world box MINX MINY MINZ MAXX MAXY MAXZ (half-open)")->expected(6);
    app.add_option("--pad", s.grid.pad, "Margin of empty voxels on every side")->capture_default_str();
    app.add_option("--conservative", o.modeName, "Mode: auto (hw where available, else edge), edge, hw, msaa, none")
        ->check(CLI::IsMember({"auto", "edge", "hw", "msaa", "none"}))
        ->capture_default_str();
    app.add_option("--surface", o.surfaceName,
                   "conservative (26-separating, every touched voxel) or thin (6-separating)")
        ->check(CLI::IsMember({"conservative", "thin"}))
        ->capture_default_str();
    app.add_flag("--reference", s.reference, "Exact CPU voxelizer (no Vulkan needed)");
    app.add_option("--attributes", o.attributeNames,
                   "Bake what the surface carries, comma-separated: color (material x texture x vertex colour), "
                   "normal, material (index); exact modes only (README, Attributes)")
        ->delimiter(',')
        ->check(CLI::IsMember(attributeNameList()))
        ->type_name("LIST");
    app.add_option("--fill", o.fillName,
                   "surface (the surface voxels) or solid (also every voxel whose centre is inside: generalized "
                   "winding number by six axis rays, README Solid fill)")
        ->check(CLI::IsMember({"surface", "solid"}))
        ->capture_default_str();
    o.sdf = app.add_option("--sdf", o.sdfText,
                           "Write a signed distance field instead of voxels: exact distances within HALF_WIDTH voxels "
                           "of the surface (default " +
                               shortestText(kDefaultSdfHalfWidth) +
                               "), negative inside; .vdb level set or .nhdr/.raw float32 (README Solid fill)")
                ->expected(0, 1)
                ->type_name("[HALF_WIDTH]");
    app.add_flag("--palette-from-textures", s.paletteFromTextures,
                 "With --attributes color: snap every voxel's colour to the nearest of at most 255 colours taken from "
                 "the textures' texels, so a .vox palette holds only colours the textures have");
    app.add_flag("--ignore-bad-textures", s.ignoreBadTextures,
                 "With --attributes: a texture that cannot be decoded (KTX2, WebP, corrupt) is ignored with a warning "
                 "instead of failing with exit 5");
    app.add_option("--attributes-on", o.attributesOnName,
                   "Where --attributes are computed: auto (the GPU attribute pass on a GPU, the CPU rule on a CPU "
                   "device such as lavapipe and with --reference), gpu, cpu; the same attributes either way")
        ->check(CLI::IsMember({"auto", "gpu", "cpu"}))
        ->capture_default_str();
    app.add_option("--sdf-on", o.sdfOnName,
                   "Where --sdf's distances are computed: cpu, or gpu (the GPU distance pass on the device, the same "
                   "distances; the inside rule runs on the CPU either way)")
        ->check(CLI::IsMember({"gpu", "cpu"}))
        ->capture_default_str();
    app.add_option("--small-triangles", s.smallTriangleArea,
                   "Hybrid pipeline (edge, hw): triangles whose projected bounding box covers at most PIXELS of a "
                   "tile run in a compute pass instead of the rasterizer, with the same voxels; 0 rasterizes all "
                   "(default and maximum " +
                       std::to_string(kMaxSmallArea) + ")")
        ->type_name("PIXELS");
    app.add_option("--device", s.device, "Vulkan device index or name substring (see --list-devices)");
    app.add_option("--max-raw-bytes", s.maxRawBytes, "Refuse .raw outputs (and .binvox, dense too) larger than this")
        ->check(CLI::NonNegativeNumber)
        ->capture_default_str();
    app.add_option("--allow-dir", s.allowedDirs,
                   "A folder besides an input's own from which the files it names (glTF buffers, OBJ material "
                   "libraries) may be read; repeatable")
        ->type_name("DIR");
    app.add_option("--max-input-bytes", s.maxInputBytes,
                   "Refuse an input whose file and the files it names exceed this many bytes")
        ->check(CLI::NonNegativeNumber)
        ->capture_default_str();
    app.add_option("--max-triangles", s.maxTriangles,
                   "Refuse an input declaring more triangles (instancing counted) before reading them")
        ->check(CLI::NonNegativeNumber)
        ->capture_default_str();
    app.add_option("--max-voxels", s.maxVoxels,
                   "Refuse a run whose occupied voxels, estimated from the triangles' areas, exceed this")
        ->check(CLI::NonNegativeNumber)
        ->capture_default_str();
    app.add_flag("--validation", s.validation, "Enable the Vulkan validation layer; its errors fail the run");
}

void addOptions(CLI::App& app, Options& o)
{
    addInputOutput(app, o.settings);
    addBakeOptions(app, o);
    app.add_flag("--list-devices", o.listDevices, "List Vulkan devices and the modes they support, then exit");
    app.add_option("--stats", o.statsName, "Print run statistics to stdout: json")->check(CLI::IsMember({"json"}));
    app.add_flag("-q,--quiet", o.quiet, "Only errors on stderr");
    app.add_flag("-v,--verbose", o.verbose, "More log output (-vv for debug)");
    addSubcommands(app, o);
}

// info, compare, preview.
void addSubcommands(CLI::App& app, Options& o)
{
    o.info = app.add_subcommand("info", "Print a canonical digest of an output file (.vdb, .nhdr/.raw, .ply, .binvox, .vox, .nvdb)");
    o.info->add_option("file", o.infoPath, "Output file to describe")->required();
    o.info->add_flag("--json", o.infoJson, "JSON on stdout");

    o.compare =
        app.add_subcommand("compare", "Compare two outputs on the same grid: occupancy, and the colour, normal and "
                                      "material both files have (exit 0 identical, 7 differ)");
    o.compare->add_option("a", o.cmpA, "First file")->required();
    o.compare->add_option("b", o.cmpB, "Second file")->required();
    o.compare->add_option("--max-diff", o.maxDiff, "Tolerate up to K differing voxels (also per attribute)")
        ->check(CLI::NonNegativeNumber);
    o.compare
        ->add_option("--color-tolerance", o.tolerance.colorSteps,
                     "Colours equal within N steps of 8-bit sRGB per channel (where both files have colour)")
        ->check(CLI::Range(0, 255))
        ->type_name("N")
        ->capture_default_str();
    o.compare
        ->add_option("--normal-tolerance", o.tolerance.normalDegrees,
                     "Normals equal within DEG degrees (where both files have normals)")
        ->check(CLI::Range(0.0, 180.0))
        ->type_name("DEG")
        ->capture_default_str();
    o.compare->add_flag("--json", o.cmpJson, "JSON on stdout");
    o.compare->add_option("--diff-image", o.diffImage,
                          "Also write a PNG of both files' voxels (same grid): grey in both, red only in A, blue only "
                          "in B")
        ->type_name("PNG");
    addPictureOptions(o.compare, o);

    o.preview = app.add_subcommand("preview", "Write a PNG picture of an output file: orthographic, depth-shaded, in "
                                              "the file's colours where it has them");
    o.preview->add_option("file", o.previewPath, "Output file to picture (any format info reads)")->required();
    o.preview->add_option("-o,--output", o.previewOut, "PNG to write")->required()->type_name("PNG");
    addPictureOptions(o.preview, o);
    app.require_subcommand(0, 1);
}

// The parsed names and values as Settings; the rules about which combine are bake::validate's.
Settings toSettings(Options& o)
{
    Settings s = std::move(o.settings);
    if (!o.formatName.empty())
        s.format = enumMap({Format::Vdb, Format::Raw, Format::Ply, Format::Binvox, Format::Vox, Format::Nvdb}).at(o.formatName);
    s.mode = enumMap({Mode::None, Mode::Msaa, Mode::Edge, Mode::Hw, Mode::Auto}).at(o.modeName);
    s.surface = o.surfaceName == "thin" ? Surface::Thin : Surface::Conservative;
    const auto device = [](const std::string& name)
    { return name == "gpu" ? AttributeDevice::Gpu : name == "cpu" ? AttributeDevice::Cpu : AttributeDevice::Auto; };
    s.attributesOn = device(o.attributesOnName);
    s.sdfOn = device(o.sdfOnName);
    for (const std::string& name : o.attributeNames)
        for (const auto& [bit, known] : kAttributeNames)
            if (name == known)
                s.attributes |= bit;
    s.fill = o.fillName == "solid" ? Fill::Solid : Fill::Surface;
    if (o.sdf->count())
    {
        char* end = nullptr;
        const double hw = o.sdfText.empty() ? kDefaultSdfHalfWidth : std::strtod(o.sdfText.c_str(), &end);
        if (!o.sdfText.empty() && (end == o.sdfText.c_str() || *end != '\0'))
            throw UsageError("--sdf " + o.sdfText + ": not a number (a half width in voxels)");
        s.sdfHalfWidth = hw;
    }
    s.grid.resolution = o.resolution;
    s.grid.voxelSize = o.voxelSize;
    if (!o.bounds.empty())
        s.grid.bounds = Aabb{{o.bounds[0], o.bounds[1], o.bounds[2]}, {o.bounds[3], o.bounds[4], o.bounds[5]}};
    return s;
}

// 'voxelize batch' (README "Batch"): its own options, and the bake options its command line gives as the defaults of
// every asset.
struct BatchArgs
{
    CLI::App* app = nullptr;
    Options defaults;                    // the bake options on the batch's command line
    std::vector<const CLI::Option*> own; // the batch's own options (not defaults)
    std::string manifest, inputs, outDir, report = "-", shard;
    bool resume = false;
    unsigned queueDepth = 0, jobs = 0;
};

void addBatch(CLI::App& app, BatchArgs& b, Options& o)
{
    b.app = app.add_subcommand("batch", "Bake many assets through one device: a JSON Lines MANIFEST, or --inputs and "
                                        "--out-dir; the bake options given here are every asset's defaults");
    b.own = {
        b.app->add_option("manifest", b.manifest,
                          "JSON Lines: one asset a line, {\"input\", \"output\", options by long "
                          "name} ('-': stdin)"),
        b.app
            ->add_option("--inputs", b.inputs,
                         "Instead of a manifest: a folder (its .obj, .gltf, .glb files) or a glob")
            ->type_name("DIR|GLOB"),
        b.app->add_option("--out-dir", b.outDir, "With --inputs: the folder of the outputs (NAME.vdb, or by --format)")
            ->type_name("DIR"),
        b.app
            ->add_option("--report", b.report,
                         "One JSON line per asset and a summary line, flushed as assets finish "
                         "('-': stdout)")
            ->capture_default_str(),
        b.app->add_flag("--resume", b.resume,
                        "Skip assets that --report FILE lists as made with the same options and "
                        "inputs whose output exists; the report is appended to"),
        b.app->add_option("--shard", b.shard, "Only the assets K, K+N, K+2N, ... (0 <= K < N)")->type_name("K/N"),
        b.app->add_option("--queue-depth", b.queueDepth, "Assets in memory at once, at most (default max(8, 3 x jobs))")
            ->check(CLI::Range(1u, 1024u)),
        b.app->add_option("--jobs", b.jobs, "Loader threads and writer threads, each (default: half the cores, 1-4)")
            ->check(CLI::Range(1u, 64u)),
        b.app->add_flag("-q,--quiet", o.quiet, "Only errors on stderr"),
        b.app->add_flag("-v,--verbose", o.verbose, "More log output (-vv for debug)"),
    };
    addBakeOptions(*b.app, b.defaults);
}

// The batch command line's bake options, as manifest values, in the command line's order of definition.
std::vector<std::pair<std::string, bake::ManifestValue>> batchDefaults(const BatchArgs& b)
{
    std::vector<std::pair<std::string, bake::ManifestValue>> d;
    for (const CLI::Option* opt : b.app->get_options())
    {
        if (opt->count() == 0 || opt->get_lnames().empty() || std::find(b.own.begin(), b.own.end(), opt) != b.own.end())
            continue;
        bake::ManifestValue v;
        v.isBool = opt->get_type_size_max() == 0;
        v.boolean = true;
        if (!v.isBool)
            v.values = opt->results();
        d.emplace_back(opt->get_lnames()[0], std::move(v));
    }
    return d;
}

// One manifest line's settings: the batch's defaults, the line's options over them (displacing the defaults they
// exclude, as --voxel-size does -r), parsed by the single-asset command line's own parser.
Settings lineSettings(const bake::ManifestEntry& m, const BatchArgs& b)
{
    auto merged = batchDefaults(b);
    for (const auto& [name, value] : m.options)
    {
        CLI::Option* opt = b.app->get_option_no_throw("--" + name);
        if (opt && std::find(b.own.begin(), b.own.end(), opt) != b.own.end())
            throw UsageError("\"" + name + "\" is an option of the batch, not of an asset");
        if (opt && opt->get_type_size_max() == 0 && !value.isBool)
            throw UsageError("\"" + name + "\" is a flag: true or false");
        std::erase_if(merged,
                      [&](const auto& d)
                      {
                          CLI::Option* other = b.app->get_option_no_throw("--" + d.first);
                          return d.first == name ||
                                 (opt && other &&
                                  (opt->get_excludes().count(other) || other->get_excludes().count(opt)));
                      });
        merged.emplace_back(name, value);
    }
    std::vector<std::string> args{"-o", m.output};
    for (const auto& [name, value] : merged)
    {
        if (value.isBool && !value.boolean)
            continue;
        args.push_back("--" + name);
        args.insert(args.end(), value.values.begin(), value.values.end());
    }
    args.push_back("--");
    args.insert(args.end(), m.inputs.begin(), m.inputs.end());
    std::reverse(args.begin(), args.end()); // CLI11 takes them last first
    CLI::App app;
    Options o;
    addInputOutput(app, o.settings);
    addBakeOptions(app, o);
    try
    {
        app.parse(std::move(args));
    }
    catch (const CLI::ParseError& e)
    {
        throw UsageError(std::string(e.what()) + ". See 'voxelize --help'");
    }
    return toSettings(o);
}

std::pair<uint64_t, uint64_t> parseShard(const std::string& text)
{
    unsigned long long k = 0, n = 0;
    char end = 0;
    if (text.empty())
        return {0, 1};
    if (std::sscanf(text.c_str(), "%llu/%llu%c", &k, &n, &end) != 2 || n == 0 || k >= n)
        throw UsageError("--shard " + text + ": expected K/N with 0 <= K < N; see 'voxelize --help'");
    return {k, n};
}

bool isMeshFile(const std::filesystem::path& p)
{
    std::string ext = p.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return ext == ".obj" || ext == ".gltf" || ext == ".glb";
}

// --inputs: a folder's mesh files, or a glob's matches, in byte order of their names.
std::vector<std::string> expandInputs(const std::string& pattern)
{
    std::vector<std::string> files;
    std::error_code ec;
    if (std::filesystem::is_directory(pattern, ec))
    {
        for (const auto& e : std::filesystem::directory_iterator(pattern, ec))
            if (isMeshFile(e.path()) && !e.is_directory(ec))
                files.push_back(e.path().string());
        if (ec)
            throw IoError(pattern + ": cannot list the folder: " + ec.message());
        std::sort(files.begin(), files.end());
    }
    else
    {
        glob_t g{};
        const int rc = glob(pattern.c_str(), 0, nullptr, &g);
        for (size_t i = 0; rc == 0 && i < g.gl_pathc; ++i)
            files.push_back(g.gl_pathv[i]);
        globfree(&g);
    }
    if (files.empty())
        throw UsageError("--inputs " + pattern + ": no .obj, .gltf or .glb file matches");
    return files;
}

// The assets of the batch's source, taken one at a time (a manifest is read as the batch goes, never whole).
class BatchSource
{
public:
    explicit BatchSource(const BatchArgs& b) : mArgs(b), mShard(parseShard(b.shard))
    {
        if (b.manifest.empty() == b.inputs.empty())
            throw UsageError(
                "batch: give a MANIFEST or --inputs (and --out-dir), not both; see 'voxelize batch --help'");
        if (!b.inputs.empty())
        {
            if (b.outDir.empty())
                throw UsageError("batch --inputs needs --out-dir");
            const char* ext = b.defaults.formatName == "raw"   ? ".nhdr"
                              : b.defaults.formatName == "ply" ? ".ply"
                                                               : ".vdb";
            std::map<std::string, std::string> outputs;
            for (const std::string& in : expandInputs(b.inputs))
            {
                const std::string out =
                    (std::filesystem::path(b.outDir) / std::filesystem::path(in).stem()).string() + ext;
                if (!outputs.emplace(out, in).second)
                    throw UsageError("batch --inputs: " + outputs[out] + " and " + in + " would both write " + out);
                mList.push_back({{in}, out, {}});
            }
        }
        else if (b.manifest != "-")
        {
            mFile.open(b.manifest);
            if (!mFile)
                throw IoError(b.manifest + ": cannot open the manifest: " + std::strerror(errno));
        }
        else if (!b.outDir.empty())
            throw UsageError("batch: --out-dir goes with --inputs");
    }

    std::optional<bake::BatchAsset> next()
    {
        for (;;)
        {
            std::optional<bake::BatchAsset> a = read();
            if (!a || a->index % mShard.second == mShard.first)
                return a;
        }
    }

private:
    std::optional<bake::BatchAsset> read()
    {
        bake::BatchAsset a;
        a.index = mIndex;
        std::optional<bake::ManifestEntry> entry;
        std::string where;
        try
        {
            if (!mArgs.inputs.empty())
            {
                if (mIndex >= mList.size())
                    return std::nullopt;
                entry = mList[mIndex];
                where = entry->inputs[0];
            }
            else
            {
                std::string line;
                do
                {
                    if (!std::getline(mArgs.manifest == "-" ? std::cin : mFile, line))
                        return std::nullopt;
                    ++mLine;
                } while (line.find_first_not_of(" \t\r") == std::string::npos);
                where = mArgs.manifest + ":" + std::to_string(mLine);
                entry = bake::parseManifestLine(line);
            }
            ++mIndex;
            a.settings = lineSettings(*entry, mArgs);
        }
        catch (const Error& e)
        {
            mIndex = a.index + 1;
            a.refused = bake::Failure{int(e.code()), where + ": " + e.what()};
            if (entry)
            {
                a.settings.inputs = entry->inputs;
                a.settings.output = entry->output;
            }
        }
        return a;
    }

    const BatchArgs& mArgs;
    std::pair<uint64_t, uint64_t> mShard;
    std::vector<bake::ManifestEntry> mList; // --inputs
    std::ifstream mFile;
    uint64_t mIndex = 0, mLine = 0;
};

// Where the report goes: stdout or a file, a line at a time, flushed. A write error is remembered, never thrown
// (the batch's threads call it).
class ReportSink
{
public:
    ReportSink(const std::string& path, bool append) : mPath(path)
    {
        mFile = path == "-" ? stdout : std::fopen(path.c_str(), append ? "a" : "w");
        if (!mFile)
            throw IoError(path + ": cannot write the report: " + std::strerror(errno));
    }
    ~ReportSink()
    {
        if (mFile && mFile != stdout)
            std::fclose(mFile);
    }
    void line(const std::string& text)
    {
        if (std::fprintf(mFile, "%s\n", text.c_str()) < 0 || std::fflush(mFile) != 0)
            mFailed = true;
    }
    void check() const
    {
        if (mFailed)
            throw IoError(mPath + ": writing the report failed");
    }

private:
    std::string mPath;
    std::FILE* mFile = nullptr;
    bool mFailed = false;
};

int runBatch(BatchArgs& b)
{
    BatchSource source(b);
    if (b.resume && b.report == "-")
        throw UsageError("--resume reads the report of the earlier run: give it with --report FILE");
    const bake::ResumeRecords records = b.resume ? bake::readResumeRecords(b.report) : bake::ResumeRecords{};
    ReportSink sink(b.report, b.resume);
    const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
    bake::BatchOptions options;
    options.loaders = options.writers = b.jobs ? b.jobs : std::clamp(cores / 2, 1u, 4u);
    options.queueDepth = b.queueDepth ? b.queueDepth : std::max(8u, 3 * options.loaders);
    options.resume = b.resume ? &records : nullptr;
    Options defaults = b.defaults;
    options.warmDevice = toSettings(defaults);
    const bake::BatchSummary summary =
        bake::runBatch([&] { return source.next(); }, options, [&](const std::string& line) { sink.line(line); });
    sink.check();
    spdlog::info("batch: {} assets, {} ok, {} skipped, {} failed, {} cancelled", summary.assets, summary.ok,
                 summary.skipped, summary.failed, summary.cancelled);
    return summary.exitCode;
}

int dispatch(Options& o, BatchArgs& b)
{
    if (*b.app)
        return runBatch(b);
    if (*o.info)
        return runInfo(o.infoPath, o.infoJson);
    if (*o.compare)
        return runCompare(o.cmpA, o.cmpB, o.maxDiff, o.tolerance, o.cmpJson, o.diffImage, o.view, o.previewSize);
    if (*o.preview)
        return runPreview(o.previewPath, o.previewOut, o.view, o.previewSize);
    if (o.listDevices)
        return runListDevices();
    const bool progress = !o.quiet && isatty(STDERR_FILENO);
    const bool stats = !o.statsName.empty();
    return runBake(toSettings(o), stats, progress);
}
} // namespace

int run(int argc, char** argv)
{
    std::setlocale(LC_ALL, "C");
    CLI::App app{
        "voxelize: bake triangle meshes (OBJ, glTF 2.0, STL, PLY, OFF) into voxel grids (.vdb, .raw+.nhdr, .ply, .binvox, "
        ".vox, .nvdb) on the "
        "GPU through Vulkan.\n  voxelize [options] INPUT... -o OUTPUT | info FILE | compare A B | preview FILE -o PNG | "
        "batch MANIFEST | --list-devices",
        "voxelize"};
    app.footer(std::string("\n") + kExamples + "\n" + kExitCodes +
               "\nGrid convention: voxel (i,j,k) is the half-open world box [o + i*s, o + (i+1)*s) on each axis; "
               "outputs record o and s.");
    app.set_version_flag("--version", std::string("voxelize ") + VOXELIZE_VERSION);
    Options o;
    addOptions(app, o);
    BatchArgs batch;
    addBatch(app, batch, o);
    try
    {
        app.parse(argc, argv);
    }
    catch (const CLI::Success& e)
    {
        return app.exit(e); // --help, --help-all, --version
    }
    catch (const CLI::ParseError& e)
    {
        std::cerr << "voxelize: error: " << e.what() << ". See 'voxelize --help'.\n";
        return int(ExitCode::Usage);
    }

    spdlog::drop("voxelize");
    configureLogging(o.quiet ? -1 : o.verbose);
    io::removeTemporariesOnSignal();
    try
    {
        return dispatch(o, batch);
    }
    catch (...)
    {
        // Messages quote file contents (names, URIs, a parser's echo): escaped and cut, one line on a terminal.
        const bake::Failure f = bake::describeFailure(std::current_exception());
        spdlog::error("{}", printable(f.message));
        return f.exitCode;
    }
}

} // namespace vox::cli
