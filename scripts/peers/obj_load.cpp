// The OBJ load bench (scripts/bench.sh --load, issue 12): each file through io::loadMesh with the parser
// (io/obj_parser.cpp) and with the tinyobjloader path (LoadOptions::tinyobjloader), alternately so that both see the
// same cache and clock, on the one thread loading uses. Prints one line per file and parser, medians:
//   PARSER BYTES TRIANGLES CPU_MS WALL_MS PATH
// CPU_MS is the loading thread's CPU time, which a machine shared with other work (the 2-core one) stretches far
// less than the wall time.
// Usage: obj_load [--reps N] [--attributes] FILE...
#include "core/error.h"
#include "io/mesh_loader.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <ctime>
#include <vector>

namespace
{

double threadCpuMs()
{
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return double(t.tv_sec) * 1e3 + double(t.tv_nsec) * 1e-6;
}

double median(std::vector<double> v)
{
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

} // namespace

int main(int argc, char** argv)
{
    int reps = 5;
    bool attributes = false;
    std::vector<std::string> files;
    for (int i = 1; i < argc; ++i)
    {
        if (std::strcmp(argv[i], "--reps") == 0 && i + 1 < argc)
            reps = std::max(1, std::atoi(argv[++i]));
        else if (std::strcmp(argv[i], "--attributes") == 0)
            attributes = true;
        else
            files.emplace_back(argv[i]);
    }
    for (const std::string& file : files)
    {
        std::vector<double> ms[2];
        std::vector<double> cpu[2];
        size_t triangles[2] = {0, 0};
        for (int r = 0; r < reps; ++r)
            for (int tinyobj = 0; tinyobj < 2; ++tinyobj)
            {
                vox::io::LoadOptions options;
                options.attributes = attributes;
                options.tinyobjloader = tinyobj != 0;
                const auto start = std::chrono::steady_clock::now();
                const double cpuStart = threadCpuMs();
                try
                {
                    triangles[tinyobj] = vox::io::loadMesh(file, options).triangleCount();
                }
                catch (const vox::Error& e)
                {
                    std::fprintf(stderr, "%s\n", e.what());
                    return 1;
                }
                cpu[tinyobj].push_back(threadCpuMs() - cpuStart);
                ms[tinyobj].push_back(
                    std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
            }
        for (int tinyobj = 0; tinyobj < 2; ++tinyobj)
        {
            std::printf("%s %llu %zu %.3f %.3f %s\n", tinyobj ? "tinyobjloader" : "parser",
                        static_cast<unsigned long long>(std::filesystem::file_size(file)), triangles[tinyobj],
                        median(cpu[tinyobj]), median(ms[tinyobj]), file.c_str());
        }
    }
    return 0;
}
