#include "bake/batch.h"

#include "bake/stages.h"
#include "core/attribute_diff.h"
#include "core/cancel.h"
#include "core/error.h"
#include "gpu/context.h"
#include "gpu/pipelines.h"
#include "gpu/voxelizer.h"
#include "io/file_digest.h"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <future>
#include <memory>
#include <mutex>
#include <thread>

namespace vox::bake
{

namespace
{
using Clock = std::chrono::steady_clock;
using Json = nlohmann::ordered_json;

double msSince(Clock::time_point t0)
{
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

std::string hex64(uint64_t v)
{
    char buf[32];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
    return buf;
}

uint64_t fnv1a(std::string_view text)
{
    uint64_t h = 14695981039346656037ull;
    for (const char c : text)
        h = (h ^ uint8_t(c)) * 1099511628211ull;
    return h;
}

// Every field of Settings (and the version, whose outputs may differ), as one text: the options an output was made
// with, for --resume. A field added to Settings must be added here.
std::string settingsText(const Settings& s)
{
    Json j;
    j["version"] = VOXELIZE_VERSION;
    j["inputs"] = s.inputs;
    j["output"] = s.output;
    j["format"] = s.format ? toString(*s.format) : "";
    const GridRequest& g = s.grid;
    j["resolution"] = g.resolution ? *g.resolution : -1;
    j["voxel_size"] = g.voxelSize ? shortestText(*g.voxelSize) : "";
    Json bounds = Json::array();
    if (g.bounds)
        for (int a = 0; a < 3; ++a)
            bounds.push_back({shortestText(g.bounds->min[a]), shortestText(g.bounds->max[a])});
    j["bounds"] = bounds;
    j["pad"] = g.pad;
    j["mode"] = toString(s.mode);
    j["surface"] = toString(s.surface);
    j["reference"] = s.reference;
    j["device"] = s.device;
    j["validation"] = s.validation;
    j["small_triangles"] = s.smallTriangleArea ? *s.smallTriangleArea : -1;
    j["max_raw_bytes"] = s.maxRawBytes;
    j["allow_dir"] = s.allowedDirs;
    j["max_input_bytes"] = s.maxInputBytes;
    j["max_triangles"] = s.maxTriangles;
    j["max_voxels"] = s.maxVoxels;
    j["attributes"] = s.attributes;
    j["ignore_bad_textures"] = s.ignoreBadTextures;
    j["attributes_on"] = int(s.attributesOn);
    j["fill"] = toString(s.fill);
    j["sdf"] = s.sdfHalfWidth ? shortestText(*s.sdfHalfWidth) : "";
    j["sdf_on"] = int(s.sdfOn);
    j["palette_from_textures"] = s.paletteFromTextures;
    return j.dump();
}

// The batch's GPU: one Context (and pipeline pool) per device the assets ask for, made on first use and kept; the
// first may be made ahead, on a thread of its own, while the first assets load. A Context that could not be made
// fails every asset that asks for it, with the same error.
class BatchDevice : public detail::Device
{
public:
    void warm(const gpu::ContextOptions& options)
    {
        Slot& slot = mSlots[key(options)];
        slot.pending = std::async(std::launch::async,
                                  [options, &slot]
                                  {
                                      const auto t = Clock::now();
                                      auto ctx = std::make_unique<gpu::Context>(options);
                                      slot.createMs = msSince(t);
                                      return ctx;
                                  });
    }
    void select(const gpu::ContextOptions& options)
    {
        mCurrent = &mSlots[key(options)];
        mOptions = options;
    }
    gpu::Context& acquire(double& waitMs) override
    {
        Slot& slot = *mCurrent;
        const auto t = Clock::now();
        if (slot.error)
            std::rethrow_exception(slot.error);
        if (!slot.context)
        {
            try
            {
                if (slot.pending.valid())
                    slot.context = slot.pending.get();
                else
                {
                    slot.context = std::make_unique<gpu::Context>(mOptions);
                    slot.createMs = msSince(t);
                }
                slot.reportCreate = true;
            }
            catch (...)
            {
                slot.error = std::current_exception();
                throw;
            }
        }
        waitMs = msSince(t);
        return *slot.context;
    }
    double createMs() override
    {
        const bool first = std::exchange(mCurrent->reportCreate, false);
        return first ? mCurrent->createMs : 0.0;
    }
    gpu::PipelinePool* pipelines() override { return &mCurrent->pool; }

    uint64_t pipelineBuilds() const
    {
        uint64_t n = 0;
        for (const auto& [k, slot] : mSlots)
            n += slot.pool.builds();
        return n;
    }
    ~BatchDevice()
    {
        for (auto& [k, slot] : mSlots)
            if (slot.pending.valid())
                slot.pending.wait(); // a warm-up nobody used still finishes before its slot goes
    }

private:
    struct Slot
    {
        std::future<std::unique_ptr<gpu::Context>> pending;
        std::unique_ptr<gpu::Context> context;
        gpu::PipelinePool pool; // declared after the context: destroyed first
        std::exception_ptr error;
        double createMs = 0;
        bool reportCreate = false;
    };
    static std::string key(const gpu::ContextOptions& o) { return o.device + (o.validation ? "\n1" : "\n0"); }

    std::map<std::string, Slot> mSlots;
    Slot* mCurrent = nullptr;
    gpu::ContextOptions mOptions;
};

gpu::ContextOptions contextOptionsOf(const Settings& s)
{
    gpu::ContextOptions o;
    o.device = s.device;
    o.validation = s.validation;
    return o;
}

enum class Status
{
    Pending, // still to be baked
    Ok,
    Failed,
    Skipped,
    Cancelled,
};

const char* toString(Status s)
{
    switch (s)
    {
    case Status::Pending:
        return "pending";
    case Status::Ok:
        return "ok";
    case Status::Failed:
        return "failed";
    case Status::Skipped:
        return "skipped";
    case Status::Cancelled:
        return "cancelled";
    }
    return "?";
}

// One asset on its way through the stages.
struct Item
{
    uint64_t seq = 0;
    BatchAsset asset;
    Status status = Status::Pending;
    Failure failure;
    Result result;
    Mesh mesh;
    detail::Voxels voxels;
    std::string optionsDigest, inputDigest;
    Json digests; // of the voxels, as 'voxelize info' prints them
    Clock::time_point admitted;
    double totalMs = 0;
};
using ItemPtr = std::unique_ptr<Item>;

void fail(Item& item, std::exception_ptr error)
{
    item.failure = describeFailure(error);
    item.status = item.failure.exitCode >= int(ExitCode::Cancelled) ? Status::Cancelled : Status::Failed;
    item.mesh = Mesh();
    item.voxels = detail::Voxels();
}

// The canonical digests 'voxelize info' prints of the output: "hash" of the occupancy (of a distance field: its band,
// the level set's active voxels, as info reads them), and of each attribute.
Json voxelDigests(const detail::Voxels& v)
{
    Json j;
    if (v.distance)
    {
        VoxelSet band(v.distance->grid);
        band.mutableBricks().reserve(v.distance->bricks.size());
        for (const DistanceBrick& b : v.distance->bricks)
        {
            Brick& out = band.mutableBricks().emplace_back();
            out.coord = b.coord;
            std::copy(std::begin(b.active), std::end(b.active), out.bits);
        }
        j["hash"] = hex64(voxelHash(band)); // the bricks are canonical already: each has an active voxel
        return j;
    }
    j["hash"] = hex64(voxelHash(v.set));
    if (!v.attrs.empty())
    {
        const AttributeSummary a = summarize(v.attrs);
        if (v.attrs.mask & kAttrColor)
            j["color_hash"] = hex64(a.colorHash);
        if (v.attrs.mask & kAttrNormal)
            j["normal_hash"] = hex64(a.normalHash);
        if (v.attrs.mask & kAttrMaterial)
            j["material_hash"] = hex64(a.materialHash);
    }
    return j;
}

std::string reportLine(const Item& it)
{
    const Settings& s = it.asset.settings;
    const Result& r = it.result;
    Json j;
    j["index"] = it.asset.index;
    j["input"] = s.inputs;
    j["output"] = s.output;
    j["status"] = toString(it.status);
    j["exit_code"] = it.failure.exitCode;
    if (it.status == Status::Failed || it.status == Status::Cancelled)
        j["error"] = it.failure.message;
    if (it.status == Status::Ok)
    {
        j["triangles"] = r.sanitize.trianglesRead;
        j["grid"] = {{"dims", {r.grid.dims[0], r.grid.dims[1], r.grid.dims[2]}},
                     {"voxel_size", r.grid.voxelSize},
                     {"origin", {r.grid.origin[0], r.grid.origin[1], r.grid.origin[2]}}};
        j["occupied"] = r.occupied;
        j["mode"] = r.mode;
        Json ms = Json::object();
        for (const auto& [stage, value] : r.ms)
            ms[stage] = value;
        ms["total"] = it.totalMs;
        j["ms"] = ms;
        if (!r.warnings.empty())
            j["warnings"] = r.warnings;
    }
    if (!it.digests.is_null())
        j["digest"] = it.digests;
    if (!it.optionsDigest.empty())
        j["options_digest"] = it.optionsDigest;
    if (!it.inputDigest.empty())
        j["input_digest"] = it.inputDigest;
    return j.dump();
}

// The three stages and their hand-overs. Items are numbered as they are taken; the GPU worker takes them in that
// order, and the report is written in it, so the report does not depend on the thread counts.
class Pipeline
{
public:
    Pipeline(const std::function<std::optional<BatchAsset>()>& next, const BatchOptions& options,
             const std::function<void(const std::string&)>& report)
        : mNext(next), mOptions(options), mReport(report)
    {
    }

    BatchSummary run()
    {
        CancelScope cancellable; // for the whole batch: a first signal is a request the stages see
        const auto t0 = Clock::now();
        if (mOptions.warmDevice && !mOptions.warmDevice->reference)
            mDevice.warm(contextOptionsOf(*mOptions.warmDevice));
        std::vector<std::thread> threads;
        for (unsigned i = 0; i < std::max(1u, mOptions.loaders); ++i)
            threads.emplace_back([this] { loaderLoop(); });
        threads.emplace_back([this] { gpuLoop(); });
        for (unsigned i = 0; i < std::max(1u, mOptions.writers); ++i)
            threads.emplace_back([this] { writerLoop(); });
        for (auto& t : threads)
            t.join();
        mSummary.signal = cancelRequested();
        mSummary.exitCode = mSummary.signal   ? int(ExitCode::Cancelled) + mSummary.signal
                            : mSourceFailure  ? mSourceFailure->exitCode
                            : mSummary.failed ? int(ExitCode::BatchFailed)
                                              : 0;
        Json j;
        j["summary"] = {{"assets", mSummary.assets},
                        {"ok", mSummary.ok},
                        {"failed", mSummary.failed},
                        {"skipped", mSummary.skipped},
                        {"cancelled", mSummary.cancelled},
                        {"exit_code", mSummary.exitCode},
                        {"stopped_by_signal", mSummary.signal},
                        {"queue_depth", mOptions.queueDepth},
                        {"max_in_flight", mSummary.maxInFlight},
                        {"pipeline_builds", mDevice.pipelineBuilds()},
                        {"ms", msSince(t0)}};
        if (mSourceFailure)
            j["summary"]["error"] = mSourceFailure->message;
        mReport(j.dump());
        return mSummary;
    }

private:
    // Takes the next asset when the window has room; null when there are no more or the batch was stopped.
    ItemPtr admit()
    {
        std::unique_lock lock(mMutex);
        mChanged.wait(lock, [&] { return mInFlight < std::max(1u, mOptions.queueDepth) || mSourceDone; });
        if (mSourceDone || cancelRequested())
        {
            mSourceDone = true;
            mChanged.notify_all();
            return nullptr;
        }
        std::optional<BatchAsset> asset;
        try
        {
            asset = mNext();
        }
        catch (...)
        {
            // The manifest itself failed (a read error): the batch stops taking assets and says so.
            mSourceFailure = describeFailure(std::current_exception());
            spdlog::error("{}", mSourceFailure->message);
        }
        if (!asset)
        {
            mSourceDone = true;
            mChanged.notify_all();
            return nullptr;
        }
        auto item = std::make_unique<Item>();
        item->seq = mTaken++;
        item->asset = std::move(*asset);
        item->admitted = Clock::now();
        mSummary.maxInFlight = std::max<uint64_t>(mSummary.maxInFlight, ++mInFlight);
        return item;
    }

    void load(Item& it)
    {
        if (it.asset.refused)
        {
            it.failure = *it.asset.refused;
            it.status = Status::Failed;
            return;
        }
        const Settings& s = it.asset.settings;
        try
        {
            detail::prepare(s, it.result);
            it.optionsDigest = hex64(fnv1a(settingsText(s)));
            it.inputDigest = hex64(io::fileDigest(s.inputs));
            if (mOptions.resume)
            {
                const auto rec = mOptions.resume->find(s.output);
                std::error_code ec;
                if (rec != mOptions.resume->end() && rec->second.optionsDigest == it.optionsDigest &&
                    rec->second.inputDigest == it.inputDigest && std::filesystem::exists(s.output, ec))
                {
                    it.status = Status::Skipped;
                    it.digests = Json::parse(rec->second.digest.empty() ? "null" : rec->second.digest);
                    return;
                }
            }
            it.mesh = detail::loadInputs(s, it.result);
        }
        catch (...)
        {
            fail(it, std::current_exception());
        }
    }

    void loaderLoop()
    {
        while (ItemPtr it = admit())
        {
            load(*it);
            std::lock_guard lock(mMutex);
            mLoaded.emplace(it->seq, std::move(it));
            mChanged.notify_all();
        }
        std::lock_guard lock(mMutex);
        ++mLoadersDone;
        mChanged.notify_all();
    }

    void voxelize(Item& it)
    {
        if (it.status != Status::Pending)
            return;
        try
        {
            throwIfCancelled(); // abandoned: it waited for the GPU when the signal came
            const Settings& s = it.asset.settings;
            if (!s.reference)
                mDevice.select(contextOptionsOf(s));
            it.voxels = detail::voxelize(s, Hooks{}, std::move(it.mesh), s.reference ? nullptr : &mDevice, it.result);
            it.digests = voxelDigests(it.voxels);
        }
        catch (...)
        {
            fail(it, std::current_exception());
        }
    }

    void gpuLoop()
    {
        for (uint64_t seq = 0;; ++seq)
        {
            ItemPtr it;
            {
                std::unique_lock lock(mMutex);
                mChanged.wait(lock,
                              [&] {
                                  return mLoaded.count(seq) ||
                                         (mLoadersDone == std::max(1u, mOptions.loaders) && mLoaded.empty());
                              });
                const auto found = mLoaded.find(seq);
                if (found == mLoaded.end())
                    break;
                it = std::move(found->second);
                mLoaded.erase(found);
            }
            voxelize(*it);
            std::lock_guard lock(mMutex);
            mVoxelized.push_back(std::move(it));
            mChanged.notify_all();
        }
        std::lock_guard lock(mMutex);
        mGpuDone = true;
        mChanged.notify_all();
    }

    void write(Item& it)
    {
        if (it.status != Status::Pending)
            return;
        try
        {
            // Voxelized before any signal came, or since: written whole (the write is short; temporaries are removed
            // by a second signal).
            detail::write(it.asset.settings, std::move(it.voxels), it.result);
            it.status = Status::Ok;
        }
        catch (...)
        {
            fail(it, std::current_exception());
        }
    }

    void writerLoop()
    {
        for (;;)
        {
            ItemPtr it;
            {
                std::unique_lock lock(mMutex);
                mChanged.wait(lock, [&] { return !mVoxelized.empty() || mGpuDone; });
                if (mVoxelized.empty())
                    break;
                it = std::move(mVoxelized.front());
                mVoxelized.pop_front();
            }
            write(*it);
            it->totalMs = msSince(it->admitted);
            finish(std::move(it));
        }
    }

    // Reports every finished item whose predecessors are reported, and frees its place in the window.
    void finish(ItemPtr it)
    {
        std::lock_guard lock(mReportMutex);
        mDone.emplace(it->seq, std::move(it));
        for (auto found = mDone.find(mReported); found != mDone.end(); found = mDone.find(mReported))
        {
            const Item& done = *found->second;
            ++mSummary.assets;
            switch (done.status)
            {
            case Status::Ok:
                ++mSummary.ok;
                break;
            case Status::Skipped:
                ++mSummary.skipped;
                break;
            case Status::Cancelled:
                ++mSummary.cancelled;
                break;
            default:
                ++mSummary.failed;
                break;
            }
            mReport(reportLine(done));
            mDone.erase(found);
            ++mReported;
            std::lock_guard windowLock(mMutex);
            --mInFlight;
            mChanged.notify_all();
        }
    }

    const std::function<std::optional<BatchAsset>()>& mNext;
    const BatchOptions& mOptions;
    const std::function<void(const std::string&)>& mReport;
    BatchDevice mDevice; // used by the GPU worker alone

    std::mutex mMutex; // the window, the source and the hand-overs
    std::condition_variable mChanged;
    uint64_t mTaken = 0, mInFlight = 0;
    bool mSourceDone = false, mGpuDone = false;
    std::optional<Failure> mSourceFailure; // the manifest could not be read to its end
    unsigned mLoadersDone = 0;
    std::map<uint64_t, ItemPtr> mLoaded; // by number: loaders finish out of order
    std::deque<ItemPtr> mVoxelized;

    std::mutex mReportMutex; // the report's order; taken before mMutex
    std::map<uint64_t, ItemPtr> mDone;
    uint64_t mReported = 0;
    BatchSummary mSummary;
};

std::string valueText(const Json& v, const std::string& key)
{
    if (v.is_string())
        return v.get<std::string>();
    if (v.is_number_integer())
        return v.dump();
    if (v.is_number_float())
        return shortestText(v.get<double>());
    throw UsageError("\"" + key + "\": expected a string or a number, got " + v.dump());
}
} // namespace

BatchSummary runBatch(const std::function<std::optional<BatchAsset>()>& next, const BatchOptions& options,
                      const std::function<void(const std::string&)>& report)
{
    Pipeline pipeline(next, options, report);
    return pipeline.run();
}

ManifestEntry parseManifestLine(std::string_view line)
{
    Json j;
    try
    {
        j = Json::parse(line);
    }
    catch (const Json::exception& e)
    {
        throw UsageError(std::string("not a JSON object: ") + e.what());
    }
    if (!j.is_object())
        throw UsageError("not a JSON object");
    ManifestEntry m;
    for (const auto& [key, v] : j.items())
    {
        if (key == "input")
        {
            if (v.is_string())
                m.inputs.push_back(v.get<std::string>());
            else if (v.is_array() && !v.empty())
                for (const Json& e : v)
                    m.inputs.push_back(e.is_string() ? e.get<std::string>()
                                                     : throw UsageError("\"input\": expected paths, got " + e.dump()));
            else
                throw UsageError("\"input\": expected a path or an array of paths");
        }
        else if (key == "output")
            m.output = v.is_string() ? v.get<std::string>() : throw UsageError("\"output\": expected a path");
        else
        {
            ManifestValue value;
            if (v.is_boolean())
            {
                value.isBool = true;
                value.boolean = v.get<bool>();
            }
            else if (v.is_array())
                for (const Json& e : v)
                    value.values.push_back(valueText(e, key));
            else
                value.values.push_back(valueText(v, key));
            m.options.emplace_back(key, std::move(value));
        }
    }
    if (m.inputs.empty())
        throw UsageError("no \"input\"");
    if (m.output.empty())
        throw UsageError("no \"output\"");
    return m;
}

ResumeRecords readResumeRecords(const std::string& reportPath)
{
    ResumeRecords records;
    std::error_code ec;
    if (!std::filesystem::exists(reportPath, ec))
        return records;
    std::ifstream in(reportPath);
    if (!in)
        throw IoError(reportPath + ": cannot read the report to resume from");
    std::string line;
    while (std::getline(in, line))
    {
        const Json j = Json::parse(line, nullptr, false);
        if (!j.is_object() || !j.contains("output") || !j.contains("status") || !j["output"].is_string())
            continue;
        const std::string status = j.value("status", "");
        if (status != "ok" && status != "skipped")
            continue;
        ResumeRecord r;
        r.optionsDigest = j.value("options_digest", "");
        r.inputDigest = j.value("input_digest", "");
        r.digest = j.contains("digest") ? j["digest"].dump() : "";
        records[j["output"].get<std::string>()] = std::move(r);
    }
    if (in.bad())
        throw IoError(reportPath + ": read error in the report to resume from");
    return records;
}

} // namespace vox::bake
