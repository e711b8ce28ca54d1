#include "cli/cli.h"

#include "core/error.h"
#include "core/mesh.h"
#include "core/reference.h"
#include "core/settings.h"
#include "core/triangle_setup.h"
#include "gpu/voxelizer.h"
#include "io/mesh_loader.h"
#include "io/voxel_io.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <filesystem>
#include <future>
#include <memory>
#include <clocale>
#include <cstdio>
#include <iostream>
#include <map>

#include <unistd.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

namespace vox::cli
{

namespace
{
using Json = nlohmann::ordered_json;
using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point t0)
{
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Shortest text that reads back as the same double (what the outputs' grid_* metadata and JSON use too).
std::string num(double v)
{
    char buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}

std::string join(const std::vector<std::string>& parts, const char* sep)
{
    std::string all;
    for (const auto& p : parts)
        all += (all.empty() ? "" : sep) + p;
    return all;
}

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

const char* kExitCodes = "Exit codes:\n"
                         "  0  success\n"
                         "  1  usage error (bad option or option value)\n"
                         "  2  I/O error (a file could not be read or written)\n"
                         "  3  invalid input (malformed mesh, no usable triangles)\n"
                         "  4  GPU or runtime error\n"
                         "  5  not supported here (no Vulkan driver, mode missing on the device, out of memory)\n"
                         "  7  compare: the outputs differ\n";

const char* kExamples = "Examples:\n"
                        "  voxelize bunny.obj -r 256 -o bunny.vdb\n"
                        "  voxelize scene.glb props.obj --voxel-size 0.05 -o scene.nhdr\n"
                        "  voxelize lod0.gltf --bounds -1 -1 -1 1 1 1 -r 512 --conservative edge -o lod0.ply\n"
                        "  voxelize mesh.obj -r 128 --reference -o ref.vdb && voxelize mesh.obj -r 128 -o gpu.vdb &&\n"
                        "    voxelize compare ref.vdb gpu.vdb\n"
                        "  voxelize mesh.obj -r 128 -o out.vdb --stats json | jq .occupied\n"
                        "  voxelize info out.vdb --json\n";

void configureLogging(int verbosity)
{
    auto logger = spdlog::stderr_color_mt("voxelize");
    logger->set_pattern("voxelize: %^%l%$: %v");
    spdlog::set_default_logger(logger);
    spdlog::set_level(verbosity < 0 ? spdlog::level::err
                                    : (verbosity == 0 ? spdlog::level::warn : (verbosity == 1 ? spdlog::level::info
                                                                                              : spdlog::level::debug)));
}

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
              << "origin: " << num(g.origin[0]) << " " << num(g.origin[1]) << " " << num(g.origin[2]) << "\n"
              << "voxel_size: " << num(g.voxelSize) << "\n"
              << "occupied: " << f.set.count() << "\n";
    if (j["bbox"].is_null())
        std::cout << "bbox: empty\n";
    else
        std::cout << "bbox: " << j["bbox"][0][0] << " " << j["bbox"][0][1] << " " << j["bbox"][0][2] << " .. "
                  << j["bbox"][1][0] << " " << j["bbox"][1][1] << " " << j["bbox"][1][2] << "\n";
    std::cout << "hash: " << j["hash"].get<std::string>() << "\n";
    for (const auto& [k, v] : sortedMeta(f.meta))
        std::cout << "meta " << k << ": " << v << "\n";
    return 0;
}

int runCompare(const std::string& a, const std::string& b, uint64_t maxDiff, bool json)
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
    if (!sameGrid)
    {
        spdlog::error("{} and {} are on different grids (dims {}x{}x{} vs {}x{}x{}, voxel size {} vs {})", a, b,
                      ga.dims[0], ga.dims[1], ga.dims[2], gb.dims[0], gb.dims[1], gb.dims[2], num(ga.voxelSize),
                      num(gb.voxelSize));
        code = int(ExitCode::Differ);
    }
    else
    {
        const SetDiff d = diff(fa.set, fb.set);
        j["count_a"] = d.countA;
        j["count_b"] = d.countB;
        j["only_a"] = d.onlyA;
        j["only_b"] = d.onlyB;
        j["iou"] = d.iou();
        code = d.onlyA + d.onlyB > maxDiff ? int(ExitCode::Differ) : 0;
        if (!json)
            std::cout << "count_a: " << d.countA << "\ncount_b: " << d.countB << "\nonly_a: " << d.onlyA
                      << "\nonly_b: " << d.onlyB << "\niou: " << num(d.iou()) << "\n";
    }
    j["identical"] = code == 0 && j.value("only_a", uint64_t(1)) + j.value("only_b", uint64_t(1)) == 0;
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

struct RunStats
{
    SanitizeStats sanitize;
    uint64_t outside = 0;
    uint64_t skippedPrimitives = 0;
    std::string mode;
    uint32_t samples = 1;
    std::string device;
    uint64_t tiles = 0;
    uint32_t tilesDrawn = 0;
    int smallTriangleArea = 0;
    uint64_t computeEntries = 0, rasterEntries = 0;
    std::map<std::string, double> ms;
};

int runVoxelize(const Settings& s, bool statsJson, bool progress)
{
    const auto tTotal = Clock::now();
    const Format format = s.format ? *s.format : [&] {
        const auto f = io::formatFromPath(s.output);
        if (!f)
            throw UsageError("cannot tell the output format of '" + s.output +
                             "' (use .vdb, .nhdr, .raw or .ply, or --format); see 'voxelize --help'");
        return *f;
    }();

    // Never overwrite an input (a mesh given as its own output, or a .raw/.nhdr sibling of one).
    {
        std::vector<std::string> outs{s.output};
        if (format == Format::Raw)
        {
            const std::filesystem::path o(s.output);
            outs.push_back(o.parent_path() / (o.stem().string() + ".raw"));
            outs.push_back(o.parent_path() / (o.stem().string() + ".nhdr"));
            outs.push_back(s.output + ".nhdr");
        }
        for (const auto& in : s.inputs)
            for (const auto& out : outs)
            {
                std::error_code ec;
                if (std::filesystem::equivalent(in, out, ec))
                    throw UsageError("output '" + out + "' is the input '" + in + "'; refusing to overwrite it");
            }
    }

    RunStats st;
    gpu::GpuOptions go;
    go.mode = s.mode;
    go.device = s.device;
    go.validation = s.validation;
    go.smallTriangleArea = s.smallTriangleArea.value_or(-1);
    // The Vulkan instance and device (~150 ms in NVIDIA's driver, ~30 ms on lavapipe) are made while the mesh
    // loads. A bad input still fails first: its error is thrown here, and the context's (if any) is dropped.
    double contextMs = 0;
    std::future<std::unique_ptr<gpu::Context>> pendingContext;
    if (!s.reference)
        pendingContext = std::async(std::launch::async, [&contextMs, co = gpu::contextOptions(go)] {
            const auto t = Clock::now();
            auto ctx = std::make_unique<gpu::Context>(co);
            contextMs = msSince(t);
            return ctx;
        });
    auto t0 = Clock::now();
    Mesh mesh;
    for (const auto& in : s.inputs)
        mesh.append(io::loadMesh(in));
    st.skippedPrimitives = mesh.skippedPrimitives;
    st.ms["load"] = msSince(t0);

    st.sanitize = sanitize(mesh);
    if (st.sanitize.degenerate || st.sanitize.nonFinite)
        spdlog::warn("skipped {} degenerate triangle(s) and {} with non-finite coordinates", st.sanitize.degenerate,
                     st.sanitize.nonFinite);
    if (mesh.triangles.empty())
        throw InputError(join(s.inputs, ", ") + ": no triangles to voxelize" +
                         (st.sanitize.trianglesRead == 0
                              ? std::string(" (none found in the file)")
                              : " (read " + std::to_string(st.sanitize.trianglesRead) +
                                    ", all degenerate or with non-finite coordinates)"));

    const GridSpec grid = placeGrid(bounds(mesh), s.grid);
    spdlog::info("grid {}x{}x{}, voxel size {}, origin ({}, {}, {})", grid.dims[0], grid.dims[1], grid.dims[2],
                 num(grid.voxelSize), num(grid.origin[0]), num(grid.origin[1]), num(grid.origin[2]));
    io::checkWritable(s.output, format, grid, s.maxRawBytes);

    t0 = Clock::now();
    SetupResult setup = setupTriangles(mesh, grid, s.surface);
    st.outside = setup.outside;
    if (setup.outside)
        spdlog::warn("{} triangle(s) lie outside --bounds and were skipped", setup.outside);
    st.ms["setup"] = msSince(t0);

    VoxelSet set;
    if (s.reference)
    {
        t0 = Clock::now();
        set = voxelizeReference(setup.tris, grid);
        st.ms["voxelize"] = msSince(t0);
        st.mode = "reference";
    }
    else
    {
        // Long runs show tiles done on a terminal; pipes and logs stay quiet.
        if (progress)
            go.progress = [](uint32_t done, uint32_t total) {
                if (total > 1)
                    std::fprintf(stderr, "\rvoxelize: tile %u/%u%s", done, total, done == total ? "\n" : "");
            };
        const auto tWait = Clock::now();
        std::unique_ptr<gpu::Context> ctx = pendingContext.get();
        const double waitMs = msSince(tWait);
        gpu::GpuResult r = gpu::voxelize(*ctx, setup.tris, grid, go);
        ctx.reset(); // the device's memory goes before the write
        r.timings.startupMs += waitMs; // start-up on the critical path: what the context still took, then pipelines
        r.timings.contextMs = contextMs;
        if (r.validationErrors)
            throw RuntimeError(std::to_string(r.validationErrors) + " Vulkan validation error(s)");
        set = std::move(r.set);
        st.mode = toString(r.mode);
        st.samples = r.samples;
        st.device = r.deviceName;
        st.tiles = r.tiles;
        st.tilesDrawn = r.tilesDrawn;
        st.smallTriangleArea = r.smallTriangleArea;
        st.computeEntries = r.computeEntries;
        st.rasterEntries = r.rasterEntries;
        st.ms["startup"] = r.timings.startupMs;
        st.ms["startup_context"] = r.timings.contextMs;
        st.ms["startup_pipelines"] = r.timings.pipelinesMs;
        st.ms["bin"] = r.timings.binMs;
        st.ms["upload"] = r.timings.uploadMs;
        st.ms["voxelize"] = r.timings.voxelizeMs;
        st.ms["gpu"] = r.timings.gpuMs;
        st.ms["readback"] = r.timings.readbackMs;
    }
    spdlog::info("{} occupied voxels ({}{})", set.count(), st.mode,
                 st.mode == "msaa" ? ", " + std::to_string(st.samples) + " samples" : "");

    Metadata meta;
    meta.set("voxelize:version", VOXELIZE_VERSION);
    meta.set("voxelize:inputs", join(s.inputs, ";"));
    meta.set("voxelize:mode", st.mode);
    meta.set("voxelize:samples", std::to_string(st.samples));
    meta.set("voxelize:surface", toString(s.surface));
    meta.set("voxelize:dims", std::to_string(grid.dims[0]) + " " + std::to_string(grid.dims[1]) + " " +
                                  std::to_string(grid.dims[2]));
    meta.set("voxelize:voxel_size", num(grid.voxelSize));
    meta.set("voxelize:origin", num(grid.origin[0]) + " " + num(grid.origin[1]) + " " + num(grid.origin[2]));
    if (!st.device.empty())
        meta.set("voxelize:device", st.device);

    const uint64_t occupied = set.count();
    const size_t brickCount = set.bricks().size();
    // Nothing else is needed from here on: the mesh and records go, and the writer consumes the set.
    mesh = Mesh();
    setup = SetupResult();
#ifdef __GLIBC__
    // Hand the heap that the voxelization freed (driver, tiles, records) back before the writer's buffers grow.
    malloc_trim(0);
#endif
    t0 = Clock::now();
    io::writeVoxels(s.output, format, std::move(set), meta, s.maxRawBytes);
    st.ms["write"] = msSince(t0);
    st.ms["total"] = msSince(tTotal);

    if (statsJson)
    {
        Json j;
        j["inputs"] = s.inputs;
        j["output"] = s.output;
        j["format"] = toString(format);
        j["triangles_read"] = st.sanitize.trianglesRead;
        j["triangles_skipped"] = {{"degenerate", st.sanitize.degenerate},
                                  {"non_finite", st.sanitize.nonFinite},
                                  {"outside_bounds", st.outside}};
        j["primitives_skipped"] = st.skippedPrimitives;
        j["dims"] = {grid.dims[0], grid.dims[1], grid.dims[2]};
        j["voxel_size"] = grid.voxelSize;
        j["origin"] = {grid.origin[0], grid.origin[1], grid.origin[2]};
        j["occupied"] = occupied;
        j["bricks"] = brickCount; // 8^3 bricks holding a voxel = OpenVDB leaf nodes
        j["mode"] = st.mode;
        j["surface"] = toString(s.surface);
        j["samples"] = st.samples;
        if (!st.device.empty())
        {
            j["device"] = st.device;
            j["tiles"] = st.tiles;
            j["tiles_drawn"] = st.tilesDrawn;
            // (tile, triangle) pairs run by the compute pass and by the rasterizer; see --small-triangles.
            j["hybrid"] = {{"small_triangle_area", st.smallTriangleArea},
                           {"compute", st.computeEntries},
                           {"raster", st.rasterEntries}};
        }
        Json ms = Json::object();
        for (const char* k : {"load", "setup", "startup", "startup_context", "startup_pipelines", "bin", "upload",
                              "voxelize", "gpu", "readback", "write", "total"})
            if (st.ms.count(k))
                ms[k] = st.ms[k];
        j["ms"] = ms;
        std::cout << j.dump(2) << "\n";
    }
    return 0;
}

template <class E> std::map<std::string, E> enumMap(std::initializer_list<E> values)
{
    std::map<std::string, E> m;
    for (E v : values)
        m[toString(v)] = v;
    return m;
}
} // namespace

int run(int argc, char** argv)
{
    std::setlocale(LC_ALL, "C");
    CLI::App app{"voxelize: bake triangle meshes (OBJ, glTF 2.0) into voxel grids (.vdb, .raw+.nhdr, .ply) on the "
                 "GPU through Vulkan.\n  voxelize [options] INPUT... -o OUTPUT | info FILE | compare A B | --list-devices",
                 "voxelize"};
    app.footer(std::string("\n") + kExamples + "\n" + kExitCodes +
               "\nGrid convention: voxel (i,j,k) is the half-open world box [o + i*s, o + (i+1)*s) on each axis; "
               "outputs record o and s.");
    app.set_version_flag("--version", std::string("voxelize ") + VOXELIZE_VERSION);

    Settings s;
    std::string formatName, modeName = "auto", surfaceName = "conservative", statsName;
    std::vector<double> boundsValues;
    int quiet = 0, verbose = 0;
    bool listDevices = false;
    std::optional<int> resolution;
    std::optional<double> voxelSize;

    app.add_option("inputs", s.inputs, "Input meshes (.obj, .gltf, .glb); several give one grid of their union");
    app.add_option("-o,--output", s.output, "Output file: .vdb, .nhdr or .raw (raw + NRRD header), .ply");
    app.add_option("--format", formatName, "Output format, overriding the extension")
        ->check(CLI::IsMember({"vdb", "raw", "ply"}));
    auto* optRes = app.add_option("-r,--resolution", resolution,
                                  "Voxels along the longest axis of the bounds (default 256)");
    auto* optSize = app.add_option("--voxel-size", voxelSize, "Voxel size in world units");
    optRes->excludes(optSize);
    app.add_option("--bounds", boundsValues, "Fixed world box MINX MINY MINZ MAXX MAXY MAXZ (half-open)")
        ->expected(6);
    app.add_option("--pad", s.grid.pad, "Margin of empty voxels on every side")->capture_default_str();
    app.add_option("--conservative", modeName,
                   "Mode: auto (hw where available, else edge), edge, hw, msaa, none")
        ->check(CLI::IsMember({"auto", "edge", "hw", "msaa", "none"}))
        ->capture_default_str();
    app.add_option("--surface", surfaceName, "conservative (26-separating, every touched voxel) or thin (6-separating)")
        ->check(CLI::IsMember({"conservative", "thin"}))
        ->capture_default_str();
    app.add_flag("--reference", s.reference, "Exact CPU voxelizer (no Vulkan needed)");
    app.add_option("--small-triangles", s.smallTriangleArea,
                   "Hybrid pipeline (edge, hw): triangles whose projected bounding box covers at most PIXELS of a "
                   "tile run in a compute pass instead of the rasterizer, with the same voxels; 0 rasterizes all "
                   "(default and maximum 1024)")
        ->check(CLI::Range(0, kMaxSmallArea))
        ->type_name("PIXELS");
    app.add_option("--device", s.device, "Vulkan device index or name substring (see --list-devices)");
    app.add_flag("--list-devices", listDevices, "List Vulkan devices and the modes they support, then exit");
    app.add_option("--stats", statsName, "Print run statistics to stdout: json")->check(CLI::IsMember({"json"}));
    app.add_option("--max-raw-bytes", s.maxRawBytes, "Refuse .raw outputs larger than this")->capture_default_str();
    app.add_flag("--validation", s.validation, "Enable the Vulkan validation layer; its errors fail the run");
    app.add_flag("-q,--quiet", quiet, "Only errors on stderr");
    app.add_flag("-v,--verbose", verbose, "More log output (-vv for debug)");

    auto* info = app.add_subcommand("info", "Print a canonical digest of an output file (.vdb, .nhdr/.raw, .ply)");
    std::string infoPath;
    bool infoJson = false;
    info->add_option("file", infoPath, "Output file to describe")->required();
    info->add_flag("--json", infoJson, "JSON on stdout");

    auto* compare = app.add_subcommand("compare", "Compare two outputs on the same grid (exit 0 identical, 7 differ)");
    std::string cmpA, cmpB;
    uint64_t maxDiff = 0;
    bool cmpJson = false;
    compare->add_option("a", cmpA, "First file")->required();
    compare->add_option("b", cmpB, "Second file")->required();
    compare->add_option("--max-diff", maxDiff, "Tolerate up to K differing voxels")->check(CLI::NonNegativeNumber);
    compare->add_flag("--json", cmpJson, "JSON on stdout");
    app.require_subcommand(0, 1);

    try
    {
        app.parse(argc, argv);
    }
    catch (const CLI::CallForHelp& e)
    {
        return app.exit(e);
    }
    catch (const CLI::CallForAllHelp& e)
    {
        return app.exit(e);
    }
    catch (const CLI::CallForVersion& e)
    {
        return app.exit(e);
    }
    catch (const CLI::ParseError& e)
    {
        std::cerr << "voxelize: error: " << e.what() << ". See 'voxelize --help'.\n";
        return int(ExitCode::Usage);
    }

    spdlog::drop("voxelize");
    configureLogging(quiet ? -1 : verbose);
    io::removeTemporariesOnSignal();
    try
    {
        if (*info)
            return runInfo(infoPath, infoJson);
        if (*compare)
            return runCompare(cmpA, cmpB, maxDiff, cmpJson);
        if (listDevices)
            return runListDevices();
        if (s.inputs.empty())
            throw UsageError("no input mesh given; see 'voxelize --help'");
        if (s.output.empty())
            throw UsageError("no output given (-o FILE); see 'voxelize --help'");
        if (!formatName.empty())
            s.format = enumMap({Format::Vdb, Format::Raw, Format::Ply}).at(formatName);
        s.mode = enumMap({Mode::None, Mode::Msaa, Mode::Edge, Mode::Hw, Mode::Auto}).at(modeName);
        s.surface = surfaceName == "thin" ? Surface::Thin : Surface::Conservative;
        s.grid.resolution = resolution;
        s.grid.voxelSize = voxelSize;
        if (!resolution && !voxelSize)
            s.grid.resolution = 256;
        if (!boundsValues.empty())
            s.grid.bounds = Aabb{{boundsValues[0], boundsValues[1], boundsValues[2]},
                                 {boundsValues[3], boundsValues[4], boundsValues[5]}};
        if (s.reference && s.mode != Mode::Auto)
            throw UsageError(std::string("--reference and --conservative ") + toString(s.mode) +
                             " are mutually exclusive");
        if (s.smallTriangleArea && s.reference)
            throw UsageError("--small-triangles tunes the GPU pipeline; --reference does not use it");
        if (s.smallTriangleArea && *s.smallTriangleArea > 0 && (s.mode == Mode::None || s.mode == Mode::Msaa))
            throw UsageError(std::string("--small-triangles needs an exact mode (auto, edge, hw); --conservative ") +
                             toString(s.mode) + " is defined by the rasterizer's coverage");
        if (s.surface == Surface::Thin && (s.mode == Mode::None || s.mode == Mode::Msaa))
            throw UsageError(std::string("--surface thin needs an exact mode (auto, edge, hw or --reference); --conservative ") +
                             toString(s.mode) + " only samples the triangles");
        return runVoxelize(s, !statsName.empty(), !quiet && isatty(STDERR_FILENO));
    }
    catch (const Error& e)
    {
        spdlog::error("{}", e.what());
        return int(e.code());
    }
    catch (const std::bad_alloc&)
    {
        spdlog::error("out of host memory");
        return int(ExitCode::Unsupported);
    }
    catch (const std::exception& e)
    {
        spdlog::error("{}", e.what());
        return int(ExitCode::Runtime);
    }
}

} // namespace vox::cli
