#include "bake/bake.h"
#include "bake/stages.h"

#include "core/attributes.h"
#include "core/budget.h"
#include "core/cancel.h"
#include "core/distance.h"
#include "core/error.h"
#include "core/palette.h"
#include "core/reference.h"
#include "core/solid.h"
#include "core/triangle_setup.h"
#include "gpu/distance_pass.h"
#include "gpu/pipelines.h"
#include "gpu/voxelizer.h"
#include "io/mesh_loader.h"
#include "io/voxel_io.h"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <filesystem>
#include <future>
#include <memory>
#include <optional>
#include <thread>

#include <sched.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

namespace vox::bake
{

namespace
{
using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point t0)
{
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

std::string join(const std::vector<std::string>& parts, const char* sep)
{
    std::string all;
    for (const auto& p : parts)
        all += (all.empty() ? "" : sep) + p;
    return all;
}

void warn(Result& r, std::string message)
{
    spdlog::warn("{}", message);
    r.warnings.push_back(std::move(message));
}

// Never overwrite an input: a mesh given as its own output, or a .raw/.nhdr sibling of one.
void refuseInputAsOutput(const Settings& s, Format format)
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

// Cores this process may run on (its affinity mask: taskset, cgroup cpusets), not the machine's count.
unsigned availableCores()
{
    cpu_set_t set;
    if (sched_getaffinity(0, sizeof set, &set) == 0)
        return unsigned(CPU_COUNT(&set));
    return std::max(1u, std::thread::hardware_concurrency());
}

// The Vulkan instance and device (~150 ms in NVIDIA's driver, ~45 ms on lavapipe), made on a second thread
// while the mesh loads, where there is a second core: the single-threaded load leaves one free even on the
// 2-core CI machine, so the creation is hidden (on one core it would only compete with the load, so it is
// made when first needed). A bad input still fails first: its error is thrown by the caller, and the
// context's (if any) is dropped with the future.
class PendingContext : public detail::Device
{
public:
    explicit PendingContext(const gpu::ContextOptions& options)
        : mFuture((startTbb(), std::async(availableCores() >= 2 ? std::launch::async : std::launch::deferred,
                             [this, options]
                             {
                                 const auto t = Clock::now();
                                 auto ctx = std::make_unique<gpu::Context>(options);
                                 mCreateMs = msSince(t);
                                 return ctx;
                             })))
    {
    }
    gpu::Context& acquire(double& waitMs) override
    {
        const auto t = Clock::now();
        mContext = mFuture.get();
        waitMs = msSince(t);
        return *mContext;
    }
    void release() override { mContext.reset(); } // the device's memory goes before the write
    double createMs() override { return mCreateMs; }

private:
    // TBB loads its allocator and its thread pool's back end with dlopen on first use. The Vulkan loader's dlopen of
    // the drivers (lavapipe pulls in LLVM: ~75 ms on the 2-core machine) holds the dynamic linker's lock, so a first
    // TBB call during it (the triangle setup, right after a short load) waits for all of it (strace shows the gap).
    // Starting TBB here, before the context's thread, takes ~1 ms.
    static int startTbb()
    {
        tbb::parallel_for(0, 1, [](int) {});
        return 0;
    }

    double mCreateMs = 0; // written by the worker before the future is ready
    std::future<std::unique_ptr<gpu::Context>> mFuture;
    std::unique_ptr<gpu::Context> mContext;
};

gpu::GpuOptions gpuOptions(const Settings& s, const Hooks& hooks)
{
    gpu::GpuOptions go;
    go.mode = s.mode;
    go.device = s.device;
    go.validation = s.validation;
    go.smallTriangleArea = s.smallTriangleArea.value_or(-1);
    go.progress = hooks.tileProgress;
    go.maxTileDim = hooks.maxTileDim;
    go.attributeDevice = s.attributesOn;
    return go;
}

VoxelSet voxelizeOnGpu(detail::Device& device, const std::vector<TriSetup>& tris, const GridSpec& grid,
                       gpu::GpuOptions options, Result& r, VoxelAttributes& attrs)
{
    double waitMs = 0;
    gpu::Context& ctx = device.acquire(waitMs);
    options.pipelinePool = device.pipelines();
    gpu::GpuResult g = gpu::voxelize(ctx, tris, grid, options);
    device.release();
    if (g.validationErrors)
        throw RuntimeError(std::to_string(g.validationErrors) + " Vulkan validation error(s)");
    r.mode = toString(g.mode);
    r.samples = g.samples;
    r.device = g.deviceName;
    r.tiles = g.tiles;
    r.tilesDrawn = g.tilesDrawn;
    r.smallTriangleArea = g.smallTriangleArea;
    r.computeEntries = g.computeEntries;
    r.rasterEntries = g.rasterEntries;
    const gpu::GpuTimings& t = g.timings;
    // Start-up on the critical path: what the context still took after the load, then the pipelines.
    r.ms.insert(r.ms.end(), {{"startup", t.startupMs + waitMs},
                             {"startup_context", device.createMs()},
                             {"startup_pipelines", t.pipelinesMs},
                             {"bin", t.binMs},
                             {"upload", t.uploadMs},
                             {"voxelize", t.voxelizeMs},
                             {"gpu", t.gpuMs},
                             {"readback", t.readbackMs}});
    if (!g.attributes.empty())
    {
        attrs = std::move(g.attributes);
        r.attributesOn = "gpu";
        r.ms.emplace_back("attributes", t.attributesMs);
        spdlog::info("attributes on the GPU ({} window(s), {} voxel(s) recomputed by the CPU rule)",
                     g.attributeWindows, g.attributeRecomputed);
    }
    else if (!g.attributeObstacle.empty())
        warn(r, "attributes computed on the CPU: " + g.attributeObstacle);
    else if (options.attributes.mask && options.attributeDevice == AttributeDevice::Auto)
        spdlog::info("attributes on the CPU (--attributes-on auto: '{}' is a CPU device, where the CPU rule is faster "
                     "than the attribute pass on the same cores)",
                     g.deviceName);
    return std::move(g.set);
}

Metadata outputMetadata(const Settings& s, const Result& r)
{
    const GridSpec& g = r.grid;
    Metadata meta;
    meta.set("voxelize:version", VOXELIZE_VERSION);
    meta.set("voxelize:inputs", join(s.inputs, ";"));
    meta.set("voxelize:mode", r.mode);
    meta.set("voxelize:samples", std::to_string(r.samples));
    meta.set("voxelize:surface", toString(s.surface));
    meta.set("voxelize:dims",
             std::to_string(g.dims[0]) + " " + std::to_string(g.dims[1]) + " " + std::to_string(g.dims[2]));
    meta.set("voxelize:voxel_size", shortestText(g.voxelSize));
    meta.set("voxelize:origin",
             shortestText(g.origin[0]) + " " + shortestText(g.origin[1]) + " " + shortestText(g.origin[2]));
    if (!r.device.empty())
        meta.set("voxelize:device", r.device);
    if (s.attributes)
        meta.set("voxelize:attributes", attributeList(s.attributes));
    if (s.fill == Fill::Solid)
        meta.set("voxelize:fill", toString(s.fill));
    if (s.sdfHalfWidth)
        meta.set("voxelize:sdf_half_width", shortestText(*s.sdfHalfWidth));
    return meta;
}
// The rules of --fill solid and --sdf.
void validateSolid(const Settings& s)
{
    if (s.fill == Fill::Solid && s.attributes)
        throw UsageError("--fill solid and --attributes are mutually exclusive: interior voxels have no surface to "
                         "take attributes from");
    if (!s.sdfHalfWidth)
        return;
    const double hw = *s.sdfHalfWidth;
    if (!(hw > 0 && hw <= kMaxSdfHalfWidth))
        throw UsageError("--sdf " + shortestText(hw) + " is out of range (a half width in voxels, > 0 and <= " +
                         shortestText(kMaxSdfHalfWidth) + ")");
    if (s.fill == Fill::Solid)
        throw UsageError("--sdf and --fill solid are mutually exclusive (a distance field is not an occupancy grid)");
    if (s.attributes)
        throw UsageError("--sdf and --attributes are mutually exclusive");
    if (s.mode != Mode::Auto || s.smallTriangleArea || s.surface != Surface::Conservative)
        throw UsageError("--sdf computes exact distances to the triangles; --conservative, --small-triangles and "
                         "--surface do not apply");
}

// Above this many voxels a solid .ply (15 bytes a point) warns: a .vdb stores an interior as tiles.
constexpr uint64_t kSolidPlyWarnVoxels = uint64_t(1) << 24;

// --fill solid: the interior on the CPU (the GPU pass of issue 10 is not built yet; "fill_on" in --stats json says
// so). It needs only the mesh and the grid, so it starts beside the surface bake, on its own thread (TBB's workers
// for its tiles) while the device, or lavapipe's threads, voxelize, and joins the surface after: "fill" in --stats is
// what it adds there (the wait and the union), "fill_inside" its own time, overlapped.
class InteriorTask
{
public:
    InteriorTask(const Mesh& mesh, const GridSpec& grid)
        : mFuture(std::async(std::launch::async, [&mesh, &grid, this] {
              const auto t0 = Clock::now();
              VoxelSet inside = insideVoxels(mesh, grid);
              mMs = msSince(t0);
              return inside;
          }))
    {
    }
    // Where the bake throws before joining, the future's destructor waits for the thread (a cancellation stops it
    // at its next tile); the mesh outlives it.
    ~InteriorTask()
    {
        if (mFuture.valid())
            mFuture.wait();
    }
    InteriorTask(const InteriorTask&) = delete;
    InteriorTask& operator=(const InteriorTask&) = delete;

    // The surface set becomes the solid one. Frees the mesh.
    void join(Mesh& mesh, VoxelSet& set, Result& r)
    {
        const auto t0 = Clock::now();
        set = fillSolid(mFuture.get(), set);
        mesh = Mesh();
        r.ms.emplace_back("fill", msSince(t0));
        r.ms.emplace_back("fill_inside", mMs);
        r.fillOn = "cpu";
        if (r.format == Format::Ply && set.count() > kSolidPlyWarnVoxels)
            warn(r, "a solid grid of " + std::to_string(set.count()) + " voxels makes a .ply of " +
                        std::to_string(set.count() * 15 >> 20) + " MiB; a .vdb stores it sparsely");
    }

private:
    double mMs = 0; // written by the thread before the future is ready
    std::future<VoxelSet> mFuture;
};

// --sdf-on gpu: the distance pass (gpu/distance_pass.h) on the run's device, asked for once the band is planned (the
// context has been starting meanwhile, beside the load and the inside rule). A device the pass cannot run on is an
// error (exit 6), never a silent fall-back. Not the default: on the H100 measured the pass with the CPU's inside rule
// beside it is no faster than the CPU distances on that machine's 16 cores (README, Performance).
class DeviceBand final : public BandDevice
{
public:
    DeviceBand(detail::Device& device, Result& r) : mDevice(device), mResult(r) {}
    ~DeviceBand() override
    {
        if (mContext)
            mDevice.release();
    }
    DeviceBand(const DeviceBand&) = delete;
    DeviceBand& operator=(const DeviceBand&) = delete;

    void run(const BandDeviceInput& in, const Done& done) override
    {
        mContext = &mDevice.acquire(mWaitMs); // the pass itself refuses a device it cannot run on
        gpu::DistancePass pass(*mContext);
        pass.run(in, done);
        mTimings = pass.timings();
        if (const uint32_t errors = mContext->validationErrors())
            throw RuntimeError(std::to_string(errors) + " Vulkan validation error(s)");
        mResult.device = mContext->info().name;
    }
    double waitMs() const { return mWaitMs; }
    const gpu::DistancePass::Timings& timings() const { return mTimings; }

private:
    detail::Device& mDevice;
    Result& mResult;
    gpu::Context* mContext = nullptr;
    double mWaitMs = 0;
    gpu::DistancePass::Timings mTimings;
};

// --sdf: the distance field (core/distance.h), its distances on the device with --sdf-on gpu. "sdf" in --stats json
// is the field's time less the wait for a device still starting ("startup").
DistanceField bakeDistance(const Settings& s, Mesh& mesh, detail::Device* device, Result& r)
{
    const auto t0 = Clock::now();
    std::optional<DeviceBand> band;
    if (device && s.sdfOn == AttributeDevice::Gpu)
        band.emplace(*device, r);
    DistanceField field = signedDistance(mesh, r.grid, *s.sdfHalfWidth, band ? &*band : nullptr);
    mesh = Mesh();
    const double waitMs = band ? band->waitMs() : 0;
    r.ms.emplace_back("sdf", msSince(t0) - waitMs);
    if (band)
        r.ms.insert(r.ms.end(), {{"startup", waitMs},
                                 {"sdf_setup", band->timings().uploadMs},
                                 {"sdf_device", band->timings().deviceMs},
                                 {"sdf_bricks", band->timings().hostMs},
                                 {"sdf_inside_wait", band->insideWaitMs}});
    r.mode = "reference";
    r.fillOn = "cpu";
    r.sdfOn = band ? "gpu" : "cpu";
    r.sdfActive = field.activeCount();
    r.occupied = field.inside.count();
    r.bricks = field.bricks.size();
    spdlog::info("{} band voxels of half width {}, {} inside (distances on the {})", r.sdfActive,
                 shortestText(*s.sdfHalfWidth), r.occupied, r.sdfOn == "gpu" ? r.device : "CPU");
    return field;
}

} // namespace

void validate(const Settings& s)
{
    if (s.inputs.empty())
        throw UsageError("no input mesh given; see 'voxelize --help'");
    if (s.output.empty())
        throw UsageError("no output given (-o FILE); see 'voxelize --help'");
    const bool sampled = s.mode == Mode::None || s.mode == Mode::Msaa;
    if (s.reference && s.mode != Mode::Auto)
        throw UsageError(std::string("--reference and --conservative ") + toString(s.mode) + " are mutually exclusive");
    if (s.smallTriangleArea && s.reference)
        throw UsageError("--small-triangles tunes the GPU pipeline; --reference does not use it");
    if (s.smallTriangleArea && (*s.smallTriangleArea < 0 || *s.smallTriangleArea > kMaxSmallArea))
        throw UsageError("--small-triangles " + std::to_string(*s.smallTriangleArea) + " is out of range (0.." +
                         std::to_string(kMaxSmallArea) + ")");
    if (s.smallTriangleArea && *s.smallTriangleArea > 0 && sampled)
        throw UsageError(std::string("--small-triangles needs an exact mode (auto, edge, hw); --conservative ") +
                         toString(s.mode) + " is defined by the rasterizer's coverage");
    if (s.surface == Surface::Thin && sampled)
        throw UsageError(std::string("--surface thin needs an exact mode (auto, edge, hw or --reference); "
                                     "--conservative ") +
                         toString(s.mode) + " only samples the triangles");
    // The attribute rule weighs each triangle by its area inside each voxel of the exact set; a sampled mode's voxels
    // are not that set, so it has no defined attributes.
    if (s.attributes && sampled)
        throw UsageError(std::string("--attributes needs an exact mode (auto, edge, hw or --reference); "
                                     "--conservative ") +
                         toString(s.mode) + " only samples the triangles");
    validateSolid(s);
    if (s.paletteFromTextures && !(s.attributes & kAttrColor))
        throw UsageError("--palette-from-textures applies to --attributes color");
    if (s.ignoreBadTextures && !(s.attributes & kAttrColor))
        throw UsageError("--ignore-bad-textures applies to --attributes color; without it no texture is read");
    if (s.attributesOn != AttributeDevice::Auto && !s.attributes)
        throw UsageError("--attributes-on applies to --attributes");
    if (s.sdfOn == AttributeDevice::Gpu && !s.sdfHalfWidth)
        throw UsageError("--sdf-on applies to --sdf");
    if (s.sdfOn == AttributeDevice::Gpu && s.reference)
        throw UsageError("--sdf-on gpu needs a device; --reference computes everything on the CPU");
    if (s.attributesOn == AttributeDevice::Gpu && s.reference)
        throw UsageError("--attributes-on gpu needs a device; --reference computes everything on the CPU");
}

// --palette-from-textures: each voxel's colour becomes the nearest of at most 255 texel colours (memberPalette), so
// the output's palette holds only colours the textures have. Throws UsageError when the inputs have no texture.
void snapToTexels(const Mesh& mesh, VoxelAttributes& attrs)
{
    std::vector<Rgb8> texels;
    for (const Texture& t : mesh.textures)
        for (size_t i = 0; i + 4 <= t.rgba.size(); i += 4)
            texels.push_back({t.rgba[i], t.rgba[i + 1], t.rgba[i + 2]});
    if (texels.empty())
        throw UsageError("--palette-from-textures: the inputs have no (decoded) texture to take colours from");
    const std::vector<Rgb8> palette = memberPalette(texels);
    for (auto& c : attrs.color)
    {
        const Rgb8 e = palette[nearestEntry(palette, {linearToSrgb8(c[0]), linearToSrgb8(c[1]), linearToSrgb8(c[2])})];
        c = {srgbToLinear(float(e[0]) / 255.0f), srgbToLinear(float(e[1]) / 255.0f), srgbToLinear(float(e[2]) / 255.0f),
             c[3]};
    }
}

Format outputFormat(const Settings& s)
{
    if (s.format)
        return *s.format;
    if (const auto f = io::formatFromPath(s.output))
        return *f;
    throw UsageError("cannot tell the output format of '" + s.output +
                     "' (use .vdb, .nhdr, .raw, .ply, .binvox, .vox or .nvdb, or --format); see 'voxelize --help'");
}

namespace detail
{
void prepare(const Settings& s, Result& r)
{
    validate(s);
    r.format = outputFormat(s);
    refuseInputAsOutput(s, r.format);
}

Mesh loadInputs(const Settings& s, Result& r)
{
    const auto t0 = Clock::now();
    io::LoadOptions options;
    options.allowedDirs = s.allowedDirs;
    options.maxInputBytes = s.maxInputBytes;
    options.maxTriangles = s.maxTriangles;
    options.attributes = s.attributes != 0;
    options.ignoreBadTextures = s.ignoreBadTextures;
    Mesh mesh;
    for (const auto& in : s.inputs)
        mesh.append(io::loadMesh(in, options));
    r.skippedPrimitives = mesh.skippedPrimitives;
    r.ms.emplace_back("load", msSince(t0));
    r.sanitize = sanitize(mesh);
    if (r.sanitize.degenerate || r.sanitize.nonFinite)
        warn(r, "skipped " + std::to_string(r.sanitize.degenerate) + " degenerate triangle(s) and " +
                    std::to_string(r.sanitize.nonFinite) + " with non-finite coordinates");
    if (mesh.triangles.empty())
        throw InputError(join(s.inputs, ", ") + ": no triangles to voxelize" +
                         (r.sanitize.trianglesRead == 0 ? std::string(" (none found in the file)")
                                                        : " (read " + std::to_string(r.sanitize.trianglesRead) +
                                                              ", all degenerate or with non-finite coordinates)"));
    return mesh;
}

Voxels voxelize(const Settings& s, const Hooks& hooks, Mesh&& mesh, Device* device, Result& r)
{
    r.grid = placeGrid(bounds(mesh), s.grid);
    const GridSpec& grid = r.grid;
    spdlog::info("grid {}x{}x{}, voxel size {}, origin ({}, {}, {})", grid.dims[0], grid.dims[1], grid.dims[2],
                 shortestText(grid.voxelSize), shortestText(grid.origin[0]), shortestText(grid.origin[1]),
                 shortestText(grid.origin[2]));
    if (s.sdfHalfWidth)
        io::checkDistanceWritable(s.output, r.format, grid, s.maxRawBytes);
    else
        io::checkWritable(s.output, r.format, grid, s.maxRawBytes, s.attributes);
    checkOutputBudget(mesh, grid, s.maxVoxels); // before minutes of work on a grid far too fine
    if (s.sdfHalfWidth)
    {
        Voxels v;
        v.distance = bakeDistance(s, mesh, device, r);
        throwIfCancelled();
        return v;
    }

    std::optional<InteriorTask> interior;
    if (s.fill == Fill::Solid)
        interior.emplace(mesh, grid);
    auto t0 = Clock::now();
    SetupResult setup = setupTriangles(mesh, grid, s.surface);
    r.outsideBounds = setup.outside;
    if (setup.outside)
        warn(r, std::to_string(setup.outside) + " triangle(s) lie outside " +
                    (s.grid.bounds ? "--bounds" : "the grid") + " and were skipped");
    r.ms.emplace_back("setup", msSince(t0));
    if (!s.attributes && s.fill != Fill::Solid)
        mesh = Mesh(); // only the records are needed from here on
    throwIfCancelled();

    Voxels v;
    if (s.reference)
    {
        t0 = Clock::now();
        v.set = voxelizeReference(setup.tris, grid);
        r.ms.emplace_back("voxelize", msSince(t0));
        r.mode = "reference";
    }
    else
    {
        gpu::GpuOptions go = gpuOptions(s, hooks);
        go.attributes = {&mesh, &setup.source, s.attributes};
        v.set = voxelizeOnGpu(*device, setup.tris, grid, go, r, v.attrs);
    }
    throwIfCancelled();
    if (s.attributes && v.attrs.empty())
    {
        // --reference, or a device or data the attribute pass cannot take (warned above): the CPU rule, which the GPU
        // pass equals. --stats json says where they were computed ("attributes_on").
        t0 = Clock::now();
        v.attrs = computeAttributes(mesh, setup.tris, setup.source, grid, v.set, s.attributes);
        r.ms.emplace_back("attributes", msSince(t0));
        r.attributesOn = "cpu";
    }
    if (s.attributes && s.paletteFromTextures)
        snapToTexels(mesh, v.attrs);
    if (s.attributes)
        mesh = Mesh();
    setup = SetupResult();
    if (interior)
        interior->join(mesh, v.set, r);
    throwIfCancelled();
    spdlog::info("{} occupied voxels ({}{})", v.set.count(), r.mode,
                 r.mode == "msaa" ? ", " + std::to_string(r.samples) + " samples" : "");
    r.occupied = v.set.count();
    r.bricks = v.set.bricks().size();
    return v;
}

void write(const Settings& s, Voxels&& v, Result& r)
{
    const auto t0 = Clock::now();
    if (v.distance)
        io::writeDistance(s.output, r.format, *v.distance, outputMetadata(s, r), s.maxRawBytes);
    else
        io::writeVoxels(s.output, r.format, std::move(v.set), std::move(v.attrs), outputMetadata(s, r), s.maxRawBytes);
    r.ms.emplace_back("write", msSince(t0));
}
} // namespace detail

Result bake(const Settings& s, const Hooks& hooks)
{
    const auto tTotal = Clock::now();
    Result r;
    detail::prepare(s, r);
    std::optional<PendingContext> pending;
    if (!s.reference && (!s.sdfHalfWidth || s.sdfOn == AttributeDevice::Gpu))
        pending.emplace(gpu::contextOptions(gpuOptions(s, hooks)));

    Mesh mesh = detail::loadInputs(s, r);
    // From here until the write, a first SIGINT/SIGTERM/SIGHUP stops the bake between units of work (the loaders do
    // not poll: a signal during the load ends the process at once, before any output exists).
    std::optional<CancelScope> cancellable(std::in_place);
    detail::Voxels voxels = detail::voxelize(s, hooks, std::move(mesh), pending ? &*pending : nullptr, r);
    cancellable.reset(); // the write is short; a signal now removes the temporaries and ends the process
#ifdef __GLIBC__
    // Hand the heap that the voxelization freed (driver, tiles, records) back before the writer's buffers grow.
    malloc_trim(0);
#endif
    detail::write(s, std::move(voxels), r);
    r.ms.emplace_back("total", msSince(tTotal));
    return r;
}

Failure describeFailure(std::exception_ptr error)
{
    try
    {
        std::rethrow_exception(error);
    }
    catch (const CancelledError& e)
    {
        return {int(ExitCode::Cancelled) + e.signal, e.what()};
    }
    catch (const Error& e)
    {
        return {int(e.code()), e.what()};
    }
    catch (const std::bad_alloc&)
    {
        return {int(ExitCode::Unsupported), "out of host memory"};
    }
    catch (const std::exception& e)
    {
        return {int(ExitCode::Runtime), e.what()};
    }
}

std::string statsJson(const Settings& s, const Result& r)
{
    using Json = nlohmann::ordered_json;
    const GridSpec& g = r.grid;
    Json j;
    j["inputs"] = s.inputs;
    j["output"] = s.output;
    j["format"] = toString(r.format);
    j["triangles_read"] = r.sanitize.trianglesRead;
    j["triangles_skipped"] = {{"degenerate", r.sanitize.degenerate},
                              {"non_finite", r.sanitize.nonFinite},
                              {"outside_bounds", r.outsideBounds}};
    j["primitives_skipped"] = r.skippedPrimitives;
    j["dims"] = {g.dims[0], g.dims[1], g.dims[2]};
    j["voxel_size"] = g.voxelSize;
    j["origin"] = {g.origin[0], g.origin[1], g.origin[2]};
    j["occupied"] = r.occupied;
    j["bricks"] = r.bricks;
    j["mode"] = r.mode;
    j["surface"] = toString(s.surface);
    j["samples"] = r.samples;
    if (s.attributes)
    {
        j["attributes"] = attributeList(s.attributes);
        j["attributes_on"] = r.attributesOn;
    }
    if (s.fill == Fill::Solid)
        j["fill"] = toString(s.fill);
    if (!r.fillOn.empty())
        j["fill_on"] = r.fillOn;
    if (!r.sdfOn.empty())
        j["sdf_on"] = r.sdfOn;
    if (s.sdfHalfWidth)
        j["sdf"] = {{"half_width", *s.sdfHalfWidth}, {"active", r.sdfActive}, {"background", *s.sdfHalfWidth * g.voxelSize}};
    if (!r.device.empty())
    {
        j["device"] = r.device;
        j["tiles"] = r.tiles;
        j["tiles_drawn"] = r.tilesDrawn;
        // (tile, triangle) pairs run by the compute pass and by the rasterizer; see --small-triangles.
        j["hybrid"] = {
            {"small_triangle_area", r.smallTriangleArea}, {"compute", r.computeEntries}, {"raster", r.rasterEntries}};
    }
    Json ms = Json::object();
    for (const auto& [stage, value] : r.ms)
        ms[stage] = value;
    j["ms"] = ms;
    return j.dump(2) + "\n";
}

} // namespace vox::bake
