// The one-pass OBJ parser (io/obj_parser.cpp, issue 12) against the tinyobjloader path it replaces
// (LoadOptions::tinyobjloader), the oracle: on every OBJ of the repository and of assimp-testmodels, and on generated
// text with random spacing, line endings, negative indices, polygons and bad references, both must give the same
// mesh bit for bit (positions, triangles in order, UVs, colours, materials), the same warnings and the same error.
#include "core/error.h"
#include "io/mesh_loader.h"
#include "io/obj_parser.h"
#include "log_capture.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace
{

struct Outcome
{
    vox::Mesh mesh;
    std::string error; // what() of the error thrown, empty when the load succeeded
    int code = 0;      // its exit code
    std::string warnings;
};

Outcome load(const fs::path& path, bool tinyobj, bool attributes)
{
    vox::io::LoadOptions options;
    options.tinyobjloader = tinyobj;
    options.attributes = attributes;
    options.ignoreBadTextures = true;
    options.allowedDirs = {path.parent_path().parent_path().string()};
    Outcome out;
    vox::test::LogCapture log;
    try
    {
        out.mesh = vox::io::loadMesh(path.string(), options);
    }
    catch (const vox::Error& e)
    {
        out.error = e.what();
        out.code = int(e.code());
    }
    // Without the time stamps: "[2026-12-15 09:45:57.842] [warning] file: message" -> "[warning] file: message".
    const std::string text = log.text();
    for (size_t pos = 0; pos < text.size();)
    {
        size_t end = text.find('\n', pos);
        end = end == std::string::npos ? text.size() : end + 1;
        const size_t stamp = text.find("] ", pos);
        out.warnings.append(text, stamp < end ? stamp + 2 : pos, end - (stamp < end ? stamp + 2 : pos));
        pos = end;
    }
    return out;
}

template <typename T> bool sameBytes(const std::vector<T>& a, const std::vector<T>& b)
{
    return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

// Both paths on `path`, with and without attributes; true when they agree (failures say where they do not).
bool agree(const fs::path& path)
{
    bool same = true;
    for (const bool attributes : {false, true})
    {
        SCOPED_TRACE(path.string() + (attributes ? " with attributes" : ""));
        const Outcome ours = load(path, false, attributes);
        const Outcome oracle = load(path, true, attributes);
        const vox::Mesh& a = ours.mesh;
        const vox::Mesh& b = oracle.mesh;
        EXPECT_EQ(ours.error, oracle.error);
        EXPECT_EQ(ours.code, oracle.code);
        EXPECT_EQ(ours.warnings, oracle.warnings);
        EXPECT_TRUE(sameBytes(a.positions, b.positions)) << a.positions.size() << " vs " << b.positions.size();
        EXPECT_EQ(a.triangles, b.triangles);
        EXPECT_TRUE(sameBytes(a.cornerUv, b.cornerUv));
        EXPECT_TRUE(sameBytes(a.cornerColor, b.cornerColor));
        EXPECT_EQ(a.triangleMaterial, b.triangleMaterial);
        EXPECT_EQ(a.skippedPrimitives, b.skippedPrimitives);
        EXPECT_EQ(a.materials.size(), b.materials.size());
        EXPECT_EQ(a.textures.size(), b.textures.size());
        for (size_t i = 0; i < std::min(a.materials.size(), b.materials.size()); ++i)
        {
            EXPECT_EQ(a.materials[i].name, b.materials[i].name);
            EXPECT_EQ(a.materials[i].baseColor, b.materials[i].baseColor);
            EXPECT_EQ(a.materials[i].baseColorTexture.texture, b.materials[i].baseColorTexture.texture);
        }
        same = same && !testing::Test::HasFailure();
    }
    return same;
}

// "<prefix><i>.obj" (built by appending: GCC 12 gives a false -Wrestrict for "literal" + std::string).
std::string numbered(const char* prefix, size_t i)
{
    std::string name = prefix;
    name += std::to_string(i);
    name += ".obj";
    return name;
}

std::vector<fs::path> objFiles(const fs::path& root)
{
    std::vector<fs::path> out;
    std::error_code ec;
    if (!fs::is_directory(root, ec))
        return out;
    for (const auto& entry : fs::recursive_directory_iterator(root, ec))
    {
        std::string ext = entry.path().extension().string();
        for (char& c : ext)
            c = char(std::tolower(static_cast<unsigned char>(c)));
        if (entry.is_regular_file(ec) && ext == ".obj")
            out.push_back(entry.path());
    }
    std::sort(out.begin(), out.end());
    return out;
}

} // namespace

TEST(ObjParser, RepositoryFilesMatchTinyobjloader)
{
    const fs::path source = VOXELIZE_SOURCE_DIR;
    std::vector<fs::path> files = objFiles(source / "examples");
    for (const fs::path& f : objFiles(source / "tests"))
        files.push_back(f);
    ASSERT_FALSE(files.empty());
    for (const fs::path& f : files)
        agree(f);
}

TEST(ObjParser, AssimpModelsMatchTinyobjloader)
{
    const std::vector<fs::path> files = objFiles("/usr/share/assimp/models");
    if (files.empty())
        GTEST_SKIP() << "assimp-testmodels not installed";
    for (const fs::path& f : files)
        agree(f);
}

// Numbers: every token tinyobjloader reads the same (bit for bit, and the same success), except where its sum of
// powers of ten lands on the wrong float: there the parser's float is the exactly rounded one (glibc's strtof, in
// the C locale, rounds exactly).
TEST(ObjParser, NumbersAsTinyobjloaderOrExactlyRounded)
{
    std::mt19937 rng(12);
    const std::vector<std::string> odd = {
        "0", "-0", "+0", ".", "-.", "+.", ".5", "-.5", "5.", "1e", "1e+", "1E-x", "1.e5", ".e5", "0e400", "1e400",
        "-1e400", "1e-400", "1e39", "3.4028235e38", "3.4028236e38", "1e-45", "7e-46", "1e99999999999", "nan", "inf",
        "+-1", "--1", "1.5.3", "1e5x", "0x1p3", "12abc", "00000000000000000000001.5", "123456789012345678901234567890",
        "0.000000000000000000000000000000000000000000001", "1e300", "1e-300", "2e-38", "1.17549435e-38", "1e0",
        "4.5e-44"};
    std::vector<std::string> tokens = odd;
    std::uniform_int_distribution<int> digits(1, 12);
    std::uniform_int_distribution<int> digit(0, 9);
    std::uniform_int_distribution<int> exponent(-45, 38);
    for (int i = 0; i < 200000; ++i)
    {
        std::string t = i % 3 == 0 ? "-" : "";
        const int intDigits = digits(rng) % 4;
        for (int k = 0; k < intDigits; ++k)
            t += char('0' + digit(rng));
        t += '.';
        for (int k = digits(rng); k > 0; --k)
            t += char('0' + digit(rng));
        if (i % 5 == 0)
        {
            t += 'e';
            t += std::to_string(exponent(rng));
        }
        tokens.push_back(t);
    }
    uint64_t differ = 0;
    for (const std::string& t : tokens)
    {
        SCOPED_TRACE(t);
        float ours = 7;
        float oracle = 7;
        const char* end = t.data() + t.size();
        const bool okOurs = vox::io::detail::parseObjReal(t.data(), end, ours);
        const bool okOracle = vox::io::detail::tinyobjReal(t.data(), end, oracle);
        EXPECT_EQ(okOurs, okOracle);
        if (std::memcmp(&ours, &oracle, sizeof(float)) == 0)
            continue;
        ++differ;
        EXPECT_NE(t.find_first_of("eE"), std::string::npos) << "plain decimals agree"; // only pow(5, e) rounds off
        const float exact = std::strtof(t.c_str(), nullptr);
        EXPECT_EQ(std::memcmp(&ours, &exact, sizeof(float)), 0) << ours << " " << oracle << " " << exact;
    }
    // Differences are rare (20 in these 200000 tokens, all with an exponent) and each is tinyobjloader's error.
    EXPECT_LT(differ, tokens.size() / 1000);
}

namespace
{

// Random OBJ text: vertices (some with colours), texture coordinates, faces of 3 to 7 corners written with
// absolute or relative references in every v/vt/vn form, lines, points, groups, materials and comments, joined by
// random blanks and line endings. With `bad`, some references are zero, missing or out of range.
std::string randomObj(std::mt19937& rng, bool bad)
{
    std::uniform_int_distribution<int> pick(0, 99);
    const char* const endings[] = {"\n", "\r\n", "\r", " \n", "\t\r\n"};
    const char* const blanks[] = {" ", "  ", "\t", " \t "};
    auto blank = [&] { return std::string(blanks[pick(rng) % 4]); };
    auto number = [&](double scale)
    {
        char buf[64];
        std::snprintf(buf, sizeof buf, pick(rng) < 80 ? "%.6f" : "%.9g",
                      (pick(rng) - 50) * scale * (1 + pick(rng) / 7.0));
        return std::string(buf);
    };
    std::string text = pick(rng) < 50 ? "mtllib lib.mtl\n" : "";
    int vertices = 0;
    int texcoords = 0;
    const bool colors = pick(rng) < 30;
    for (int line = 0; line < 60; ++line)
    {
        const int kind = pick(rng);
        std::string l = pick(rng) < 10 ? blank() : "";
        if (kind < 35 || vertices < 3)
        {
            l += "v" + blank() + number(0.1) + blank() + number(0.1) + blank() + number(0.1);
            if (colors && pick(rng) < 97)
                l += blank() + number(0.02) + blank() + number(0.02) + blank() + number(0.02);
            ++vertices;
        }
        else if (kind < 45)
        {
            l += "vt" + blank() + number(0.02) + blank() + number(0.02);
            ++texcoords;
        }
        else if (kind < 80)
        {
            const int corners = 3 + pick(rng) % 5 - (pick(rng) < 5 ? 2 : 0);
            l += "f";
            for (int k = 0; k < corners; ++k)
            {
                int v = 1 + pick(rng) % vertices;
                if (bad && pick(rng) < 3)
                    v = pick(rng) < 50 ? 0 : vertices + 2;
                const std::string ref = pick(rng) < 30 ? std::to_string(v - vertices - 1) : std::to_string(v);
                const std::string vt = texcoords ? std::to_string(1 + pick(rng) % texcoords) : "";
                const int form = pick(rng) % 4;
                l += blank() + ref + (form == 1 ? "/" + vt : form == 2 ? "//1" : form == 3 ? "/" + vt + "/1" : "");
            }
        }
        else if (kind < 84)
            l += std::string(pick(rng) < 50 ? "l" : "p") + blank() + std::to_string(1 + pick(rng) % vertices) + blank() +
                 std::to_string(1 + pick(rng) % vertices);
        else if (kind < 90)
            l += std::string("usemtl") + blank() + (pick(rng) < 70 ? "red" : "missing");
        else if (kind < 94)
            l += pick(rng) < 50 ? "g" + blank() + "part" : "g" + blank();
        else if (kind < 97)
            l += "# comment f 0 0 0";
        else
            l += "s 1";
        text += l + endings[pick(rng) % 5];
    }
    if (pick(rng) < 30)
        text.resize(text.find_last_not_of("\r\n") + 1); // no line break at the end
    return text;
}

} // namespace

TEST(ObjParser, GeneratedTextMatchesTinyobjloader)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "lib.mtl", "newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1\nmap_Kd none.png\n");
    std::mt19937 rng(2026);
    int errors = 0;
    for (int i = 0; i < 300; ++i)
    {
        const std::string text = randomObj(rng, i % 3 == 0);
        const fs::path path = vox::test::writeFile(dir / numbered("r", i), text);
        if (!agree(path))
        {
            ADD_FAILURE() << "differ on:\n" << text;
            break;
        }
        errors += !load(path, false, false).error.empty();
    }
    EXPECT_GT(errors, 10); // the bad references were met
}

// Spellings that take the parser's rarer paths: continuations, NUL bytes and vertical tabs (left to tinyobjloader),
// odd numbers, over-long and overflowing indices, a UTF-8 byte order mark.
TEST(ObjParser, EdgeCasesMatchTinyobjloader)
{
    const fs::path dir = vox::test::scratchDir();
    const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    const std::vector<std::string> cases = {
        tri + "f 1 2 3",
        tri + "f 1 2 \\\n 3\n",
        tri + "# C:\\path\\\nf 1 2 3\\",
        tri + std::string("f 1 2 3\nf 1 2\0 3\n", 16),
        tri + "f \v 1 2 3\n",
        tri + "f 4294967297 2 3\n",
        tri + "f 99999999999999999999 2 3\n",
        tri + "f -1 -2 -3 -4\n",
        tri + "f 1x 2/ 3//\n",
        tri + "f /1 2 3\n",
        tri + "l 1 0\n",
        tri + "p 0\n",
        tri + "f 1 0\n",
        "v 1e 2 3\nv . -. +.5\nv 0e400 1e99999999999 1e400\nv nan -inf 1\nf 1 2 3\nf 1 3 4\n",
        "v 1 2\nv 1 2 3\nv 1 2 3\nf 1 2 3\n",
        "\xEF\xBB\xBF" + tri + "f 1 2 3\n",
        tri + "vt 0.5 0.5\nf 1/1 2/2 3/-1\nf 1/0 2/x 3/1234567890\n",
        "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 nan\nf 1 2 3\n",
        "v 0 0 0 255 0 0\nv 1 0 0 0 255 0\nv 0 1 0 0 0 255\nf 1 2 3\n",
        "mtllib\nmtllib \\ missing.mtl lib.mtl\nusemtlred\ng\n" + tri + "usemtl red\nf 1 2 3\n",
        tri + "\rf 1 2 3\r\rf 3 2 1\r\n\n",
        tri + "vw 1 1e38 1\nf 1 2 3\n",
    };
    vox::test::writeFile(dir / "lib.mtl", "newmtl red\nKd 1 0 0\n");
    for (size_t i = 0; i < cases.size(); ++i)
        agree(vox::test::writeFile(dir / numbered("e", i), cases[i]));
}
