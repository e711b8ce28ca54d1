// 'voxelize batch' in-process: outputs byte-identical to single runs, a bad asset failing alone with its exit code,
// --resume skipping exactly the finished assets, --shard partitioning the manifest, and a long manifest running in
// a bounded window (counts from the summary, never times).
#include "cli_support.h"
#include "core/voxel_set.h"
#include "io/voxel_io.h"
#include "test_support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

namespace
{
using Json = nlohmann::json;
using vox::test::runCli;
namespace fs = std::filesystem;

std::string quoted(const fs::path& p)
{
    return Json(p.string()).dump();
}

// The report's asset lines by index, and its summary.
struct Report
{
    std::vector<Json> assets;
    Json summary;
};

Report readReport(const fs::path& path)
{
    Report r;
    std::ifstream in(path);
    std::string line;
    while (std::getline(in, line))
    {
        Json j = Json::parse(line);
        if (j.contains("summary"))
            r.summary = j["summary"];
        else
            r.assets.push_back(std::move(j));
    }
    return r;
}

fs::path writeManifest(const fs::path& path, const std::vector<std::string>& lines)
{
    std::string text;
    for (const auto& l : lines)
        text += l + "\n";
    return vox::test::writeFile(path, text);
}

// A manifest line: input, output and extra JSON members ("\"resolution\": 24").
std::string line(const fs::path& input, const fs::path& output, const std::string& extra = "")
{
    return "{\"input\": " + quoted(input) + ", \"output\": " + quoted(output) + (extra.empty() ? "" : ", " + extra) +
           "}";
}

fs::path torus(const fs::path& dir)
{
    return vox::test::writeObj(dir / "torus.obj", vox::test::torusMesh({0.5f, -1.0f, 2.0f}, 2.0f, 0.7f, 36));
}

const fs::path kAssimp = "/usr/share/assimp/models";

// stem + i + ext ("o3.ply"); built by appending, which gcc 12's -Wrestrict does not misread (its bug 105329).
std::string numbered(const char* stem, uint64_t i, const char* ext)
{
    std::string s(stem);
    s += std::to_string(i);
    s += ext;
    return s;
}
} // namespace

TEST(CliBatch, OutputsAreTheBytesOfSingleRuns)
{
    const auto dir = vox::test::scratchDir();
    const fs::path mesh = torus(dir);
    const fs::path box = vox::test::writeObj(dir / "box.obj", vox::test::boxMesh({0, 0, 0}, {1, 2, 3}));
    const fs::path glb = kAssimp / "glTF2/BoxTextured-glTF-Binary/BoxTextured.glb";
    fs::create_directories(dir / "batch");
    fs::create_directories(dir / "single");
    // Each asset: the manifest's extra members, and the same options on a single command line.
    const std::vector<std::tuple<fs::path, std::string, std::string, std::vector<std::string>>> assets = {
        {mesh, "a.vdb", "\"resolution\": 40", {"-r", "40"}},
        {mesh, "b.nhdr", "\"resolution\": 24, \"surface\": \"thin\"", {"-r", "24", "--surface", "thin"}},
        {box, "c.ply", "\"voxel-size\": 0.125, \"pad\": 2", {"--voxel-size", "0.125", "--pad", "2"}},
        {mesh,
         "d.vdb",
         "\"reference\": true, \"bounds\": [-3, -4, 0, 4, 2, 4]",
         {"--reference", "--bounds", "-3", "-4", "0", "4", "2", "4", "-r", "20"}},
        {glb,
         "e.vdb",
         "\"attributes\": [\"color\", \"normal\"], \"resolution\": 32",
         {"--attributes", "color,normal", "-r", "32"}},
        {mesh, "f.vdb", "", {"-r", "20"}}, // the batch's default -r 20
    };
    std::vector<std::string> lines;
    for (const auto& [in, out, extra, args] : assets)
    {
        lines.push_back(line(in, dir / "batch" / out, extra));
        std::vector<std::string> single{in.string(), "-q", "-o", (dir / "single" / out).string()};
        single.insert(single.end(), args.begin(), args.end());
        ASSERT_EQ(runCli(single), 0) << out;
    }
    const fs::path manifest = writeManifest(dir / "m.jsonl", lines);
    ASSERT_EQ(runCli({"batch", manifest.string(), "-r", "20", "-q", "--report", (dir / "r.jsonl").string()}), 0);

    EXPECT_EQ(vox::test::listDir(dir / "batch"), vox::test::listDir(dir / "single"));
    for (const std::string& name : vox::test::listDir(dir / "single"))
        EXPECT_TRUE(vox::test::readBytes(dir / "batch" / name) == vox::test::readBytes(dir / "single" / name)) << name;

    const Report r = readReport(dir / "r.jsonl");
    ASSERT_EQ(r.assets.size(), assets.size());
    EXPECT_EQ(r.summary["ok"], assets.size());
    EXPECT_EQ(r.summary["exit_code"], 0);
    for (size_t i = 0; i < assets.size(); ++i)
    {
        const Json& a = r.assets[i];
        EXPECT_EQ(a["index"], i);
        EXPECT_EQ(a["status"], "ok");
        // The report's digest is the one 'voxelize info' computes from the file.
        const auto file = vox::io::readVoxels(a["output"].get<std::string>());
        char hash[32];
        std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(vox::voxelHash(file.set)));
        EXPECT_EQ(a["digest"]["hash"], hash) << i;
        EXPECT_EQ(a["occupied"], file.set.count());
        EXPECT_GT(a["triangles"].get<uint64_t>(), 0u);
        EXPECT_TRUE(a["ms"].contains("write"));
    }
    EXPECT_TRUE(r.assets[4]["digest"].contains("color_hash"));
}

TEST(CliBatch, ABadAssetFailsAloneWithItsExitCode)
{
    const auto dir = vox::test::scratchDir();
    const fs::path mesh = torus(dir);
    const fs::path truncated = vox::test::writeFile(dir / "bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    const fs::path manifest = writeManifest(
        dir / "m.jsonl",
        {line(mesh, dir / "0.vdb"), line(dir / "missing.obj", dir / "1.vdb"), line(truncated, dir / "2.vdb"),
         line(mesh, dir / "3.vdb", "\"resolution\": -5"), line(mesh, dir / "4.vdb", "\"no-such-option\": 1"),
         "{\"input\": 3", line(mesh, dir / "6.vdb"), line(mesh, dir / "7.vdb", "\"conservative\": \"hw\"")});
    EXPECT_EQ(runCli({"batch", manifest.string(), "-r", "16", "-q", "--report", (dir / "r.jsonl").string()}), 6);
    const Report r = readReport(dir / "r.jsonl");
    ASSERT_EQ(r.assets.size(), 8u);
    const std::vector<std::pair<std::string, int>> expected = {
        {"ok", 0}, {"failed", 2}, {"failed", 3}, {"failed", 1}, {"failed", 1}, {"failed", 1}, {"ok", 0}, {"failed", 5}};
    for (size_t i = 0; i < expected.size(); ++i)
    {
        EXPECT_EQ(r.assets[i]["status"], expected[i].first) << i;
        EXPECT_EQ(r.assets[i]["exit_code"], expected[i].second) << i;
        EXPECT_EQ(fs::exists(dir / numbered("", i, ".vdb")), expected[i].first == "ok") << i;
        if (expected[i].first == "failed")
        {
            EXPECT_FALSE(r.assets[i]["error"].get<std::string>().empty()) << i;
        }
    }
    EXPECT_NE(r.assets[1]["error"].get<std::string>().find("missing.obj"), std::string::npos);
    EXPECT_NE(r.assets[5]["error"].get<std::string>().find("m.jsonl:6"), std::string::npos);
    EXPECT_EQ(r.summary["ok"], 2);
    EXPECT_EQ(r.summary["failed"], 6);
    EXPECT_EQ(r.summary["exit_code"], 6);
    for (const auto& name : vox::test::listDir(dir))
        EXPECT_EQ(name.find(".tmp."), std::string::npos) << name;
}

TEST(CliBatch, ResumeSkipsExactlyTheFinishedAssets)
{
    const auto dir = vox::test::scratchDir();
    const fs::path mesh = torus(dir);
    const fs::path other = vox::test::writeObj(dir / "other.obj", vox::test::boxMesh({0, 0, 0}, {1, 1, 1}));
    const auto manifest = [&](const std::string& firstRes)
    {
        return writeManifest(dir / "m.jsonl",
                             {line(mesh, dir / "0.vdb", "\"resolution\": " + firstRes), line(mesh, dir / "1.vdb"),
                              line(other, dir / "2.vdb"), line(mesh, dir / "3.vdb"), line(mesh, dir / "4.vdb")});
    };
    const std::string report = (dir / "r.jsonl").string();
    ASSERT_EQ(runCli({"batch", manifest("16").string(), "-r", "12", "-q", "--report", report}), 0);
    // Asset 0's options change, 1's output goes, 2's input changes; 3 and 4 stay as they were.
    manifest("18");
    fs::remove(dir / "1.vdb");
    vox::test::writeObj(other, vox::test::boxMesh({0, 0, 0}, {1, 2, 1}));
    ASSERT_EQ(runCli({"batch", (dir / "m.jsonl").string(), "-r", "12", "-q", "--report", report, "--resume"}), 0);
    Report r = readReport(report);
    ASSERT_EQ(r.assets.size(), 10u); // appended
    const std::vector<std::string> expected = {"ok", "ok", "ok", "skipped", "skipped"};
    for (size_t i = 0; i < expected.size(); ++i)
        EXPECT_EQ(r.assets[5 + i]["status"], expected[i]) << i;
    EXPECT_EQ(r.assets[8]["digest"], r.assets[3]["digest"]);
    EXPECT_EQ(r.summary["skipped"], 2);

    // A third run: everything is recorded now, also through the skipped lines.
    ASSERT_EQ(runCli({"batch", (dir / "m.jsonl").string(), "-r", "12", "-q", "--report", report, "--resume"}), 0);
    r = readReport(report);
    EXPECT_EQ(r.summary["skipped"], 5);
    // A different default is a different option set: nothing is skipped.
    ASSERT_EQ(runCli({"batch", (dir / "m.jsonl").string(), "-r", "13", "-q", "--report", report, "--resume"}), 0);
    EXPECT_EQ(readReport(report).summary["skipped"], 1); // asset 0 sets its own resolution
    // So is a different --fill: not even asset 0 is skipped.
    ASSERT_EQ(runCli({"batch", (dir / "m.jsonl").string(), "-r", "13", "--fill", "solid", "-q", "--report", report,
                      "--resume"}),
              0);
    EXPECT_EQ(readReport(report).summary["skipped"], 0);
}

// A distance field's digest is its band's, as 'voxelize info' reads the level set (its active voxels), the same with
// the distances on the device.
TEST(CliBatch, DistanceFieldsReportTheirBandsDigest)
{
    const auto dir = vox::test::scratchDir();
    const fs::path mesh = torus(dir);
    const fs::path manifest = writeManifest(dir / "m.jsonl", {line(mesh, dir / "cpu.vdb"),
                                                              line(mesh, dir / "gpu.vdb", "\"sdf-on\": \"gpu\"")});
    ASSERT_EQ(runCli({"batch", manifest.string(), "-r", "24", "--sdf", "2", "-q", "--report",
                      (dir / "r.jsonl").string()}),
              0);
    const Report r = readReport(dir / "r.jsonl");
    ASSERT_EQ(r.assets.size(), 2u);
    const auto file = vox::io::readVoxels((dir / "cpu.vdb").string());
    ASSERT_GT(file.set.count(), 1000u);
    char hash[32];
    std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(vox::voxelHash(file.set)));
    EXPECT_EQ(r.assets[0]["digest"]["hash"], hash);
    EXPECT_EQ(r.assets[1]["digest"]["hash"], hash);
}

TEST(CliBatch, ShardsPartitionTheManifest)
{
    const auto dir = vox::test::scratchDir();
    const fs::path mesh = vox::test::writeObj(dir / "box.obj", vox::test::boxMesh({0, 0, 0}, {1, 1, 1}));
    std::vector<std::string> lines;
    for (int i = 0; i < 10; ++i)
    {
        lines.push_back(line(mesh, dir / numbered("o", uint64_t(i), ".ply")));
        if (i == 4)
            lines.push_back("   "); // blank lines are not assets
    }
    const fs::path manifest = writeManifest(dir / "m.jsonl", lines);
    std::multiset<uint64_t> seen;
    for (int k = 0; k < 3; ++k)
    {
        const fs::path report = dir / numbered("r", k, ".jsonl");
        ASSERT_EQ(runCli({"batch", manifest.string(), "--shard", numbered("", k, "/3"), "-r", "4", "-q", "--report",
                          report.string()}),
                  0);
        for (const Json& a : readReport(report).assets)
        {
            EXPECT_EQ(a["index"].get<uint64_t>() % 3, uint64_t(k));
            EXPECT_EQ(a["output"], (dir / numbered("o", a["index"].get<uint64_t>(), ".ply")).string());
            seen.insert(a["index"].get<uint64_t>());
        }
    }
    EXPECT_EQ(seen, (std::multiset<uint64_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
    EXPECT_EQ(runCli({"batch", manifest.string(), "--shard", "3/3", "-q"}), 1);
    EXPECT_EQ(runCli({"batch", manifest.string(), "--shard", "x", "-q"}), 1);
}

TEST(CliBatch, ALongManifestStaysWithinTheQueueDepth)
{
    const auto dir = vox::test::scratchDir();
    const fs::path mesh = vox::test::writeObj(dir / "box.obj", vox::test::boxMesh({0, 0, 0}, {1, 1, 1}));
    std::string text;
    const int kAssets = 400;
    for (int i = 0; i < kAssets; ++i)
        text += line(mesh, dir / "out" / numbered("o", i % 7, ".ply")) + "\n";
    fs::create_directories(dir / "out");
    const fs::path manifest = vox::test::writeFile(dir / "m.jsonl", text);
    for (const char* depth : {"1", "3"})
    {
        const fs::path report = dir / (std::string("r") + depth + ".jsonl");
        ASSERT_EQ(runCli({"batch", manifest.string(), "-r", "4", "-q", "--queue-depth", depth, "--jobs", "2",
                          "--report", report.string()}),
                  0);
        const Report r = readReport(report);
        EXPECT_EQ(r.assets.size(), size_t(kAssets));
        EXPECT_EQ(r.summary["ok"], kAssets);
        EXPECT_GE(r.summary["max_in_flight"].get<int>(), 1);
        EXPECT_LE(r.summary["max_in_flight"].get<int>(), std::stoi(depth)); // never more assets held than the depth
        EXPECT_LE(r.summary["pipeline_builds"].get<int>(), 1);              // one pipeline set for all
    }
}

TEST(CliBatch, InputsAndOutDir)
{
    const auto dir = vox::test::scratchDir();
    fs::create_directories(dir / "in");
    vox::test::writeObj(dir / "in" / "a.obj", vox::test::boxMesh({0, 0, 0}, {1, 1, 1}));
    vox::test::writeObj(dir / "in" / "b.OBJ", vox::test::boxMesh({0, 0, 0}, {2, 1, 1}));
    vox::test::writeFile(dir / "in" / "notes.txt", "not a mesh");
    fs::create_directories(dir / "out");
    EXPECT_EQ(runCli({"batch", "--inputs", (dir / "in").string(), "--out-dir", (dir / "out").string(), "--format",
                      "ply", "-r", "8", "-q", "--report", (dir / "r.jsonl").string()}),
              0);
    EXPECT_EQ(vox::test::listDir(dir / "out"), (std::vector<std::string>{"a.ply", "b.ply"}));
    EXPECT_EQ(runCli({"batch", "--inputs", (dir / "in" / "*.obj").string(), "--out-dir", (dir / "out2").string(), "-r",
                      "8", "-q", "--report", (dir / "r2.jsonl").string()}),
              6); // the folder is missing: the asset fails (2), the batch says some failed
    EXPECT_EQ(readReport(dir / "r2.jsonl").assets.at(0)["exit_code"], 2);
    // Usage errors of the batch itself.
    EXPECT_EQ(runCli({"batch", "-q"}), 1);
    EXPECT_EQ(runCli({"batch", "--inputs", (dir / "in").string(), "-q"}), 1);
    EXPECT_EQ(runCli({"batch", (dir / "none.jsonl").string(), "-q"}), 2);
    EXPECT_EQ(runCli({"batch", (dir / "none.jsonl").string(), "-o", "x.vdb", "-q"}), 1);
}
