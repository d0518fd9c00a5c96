/// @file
/// @brief decimate, called directly on a sphere merged the way merge does it (a TSDF on the
/// lattice, each of 2 × 2 × 2 voxels extracting its own cells): parameter errors, one sub-stream
/// per level with its name, error and pieces, face counts near their targets, seams kept bit for
/// bit (every seam vertex is a border vertex), any checkerboard mix of levels welds into a closed
/// manifold, the sub-block path too, and the same bytes whether the held pieces spilled or not.
#include "operators/decimate.h"

#include "engine/errors.h"
#include "operators/all_operators.h"
#include "engine/registry.h"
#include "operators/mesh/iso_surface.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/mesh/tsdf_volume.h"
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

namespace {

using namespace rf;
using rf::test::FakeContext;
using rf::test::SubstreamCollectingEmitter;

Params decimateParams(std::map<std::string, ParamValue> given = {}) {
    Params p;
    for (const auto& spec : Decimate::spec().params)
        if (spec.defaultValue) p.set(std::string(spec.name), *spec.defaultValue);
    for (auto& [k, v] : given) p.set(k, v);
    return p;
}

constexpr double kResolution = 0.01;
constexpr double kRadius = 0.6;
const std::array<double, 3> kCentre{0.0013, -0.0021, 0.0007};

/// One voxel as merge sends it: its header and its pieces.
struct MergedVoxel {
    std::shared_ptr<const VoxelInfo> info;
    std::vector<PayloadPtr> pieces;
};

/// The sphere |p − kCentre| = kRadius seen from its centre, integrated into one TSDF, and the
/// mesh of each of the 8 voxels that meet at the lattice origin, extracted from their own cubes
/// with IsoSurfaceExtractor as merge does (pieces of at most 4096 faces, so voxels come in
/// several pieces). Made once.
const std::vector<MergedVoxel>& sphereVoxels() {
    static const std::vector<MergedVoxel> voxels = [] {
        const int n = static_cast<int>(std::ceil((kRadius + 0.1) / kResolution));
        TsdfVolume volume({kResolution, 0.03}, LatticeBox{{-n, -n, -n}, {n, n, n}});
        // A Fibonacci sphere a third of a cell apart, so every cell near the surface is crossed.
        const double spacing = kResolution / 3;
        const auto count = static_cast<int>(4 * M_PI * kRadius * kRadius / (spacing * spacing));
        const double golden = M_PI * (3 - std::sqrt(5.0));
        for (int k = 0; k < count; ++k) {
            const double z = 1 - 2 * (k + 0.5) / count, r = std::sqrt(1 - z * z);
            const std::array<double, 3> dir{r * std::cos(golden * k), r * std::sin(golden * k), z};
            const std::array<float, 3> p{static_cast<float>(kCentre[0] + kRadius * dir[0]),
                                         static_cast<float>(kCentre[1] + kRadius * dir[1]),
                                         static_cast<float>(kCentre[2] + kRadius * dir[2])};
            const std::array<double, 3> towardsScanner{-dir[0], -dir[1], -dir[2]};
            volume.integrate(p, kCentre, 1.0f, &towardsScanner);
        }
        std::vector<MergedVoxel> out;
        for (int vz = 0; vz < 2; ++vz)
            for (int vy = 0; vy < 2; ++vy)
                for (int vx = 0; vx < 2; ++vx) {
                    LatticeBox own;
                    const std::array<int, 3> v{vx, vy, vz};
                    for (std::size_t a = 0; a < 3; ++a) {
                        own.lo[a] = v[a] == 0 ? -n : 0;
                        own.hi[a] = v[a] == 0 ? -1 : n - 1;
                    }
                    auto info = std::make_shared<VoxelInfo>();
                    info->voxel = {vx, vy, vz};
                    info->scans = {"sphere"};
                    MergedVoxel voxel{info, {}};
                    IsoSurfaceExtractor extractor(kResolution, 1.0f, own, 4096);
                    extractor.extract(volume, own.lo[2], own.hi[2], [&](SurfacePiece&& piece) {
                        voxel.pieces.push_back(std::make_shared<MeshPiece>(
                            info, piece.firstVertex, std::move(piece.vertices),
                            std::move(piece.faces), std::move(piece.seams)));
                    });
                    out.push_back(std::move(voxel));
                }
        return out;
    }();
    return voxels;
}

/// One level of one voxel, welded from its pieces.
struct LevelMesh {
    std::shared_ptr<const VoxelInfo> info;
    std::vector<std::array<float, 3>> vertices;
    std::vector<std::array<std::uint32_t, 3>> faces;
    std::map<std::uint32_t, std::uint64_t> seams;  ///< vertex → key
    std::vector<std::vector<std::byte>> bytes;     ///< the pieces, serialized
};

/// Appends pieces to one mesh, checking that they continue its ranks.
void append(LevelMesh& mesh, const MeshPiece& piece) {
    REQUIRE(piece.firstVertex() == mesh.vertices.size());
    for (const SeamVertex& s : piece.seams())
        mesh.seams[static_cast<std::uint32_t>(piece.firstVertex()) + s.vertex] = s.key;
    mesh.vertices.insert(mesh.vertices.end(), piece.vertices().begin(), piece.vertices().end());
    mesh.faces.insert(mesh.faces.end(), piece.faces().begin(), piece.faces().end());
    mesh.bytes.emplace_back();
    piece.serialize(mesh.bytes.back());
}

LevelMesh mergedMesh(const MergedVoxel& voxel) {
    LevelMesh mesh;
    mesh.info = voxel.info;
    for (const auto& p : voxel.pieces) append(mesh, static_cast<const MeshPiece&>(*p));
    return mesh;
}

struct Decimated {
    std::map<std::string, LevelMesh> levels;  ///< by level name
    std::vector<std::string> order;            ///< level names in the order sub-streams began
    std::map<std::string, std::uint64_t> counters;
    std::size_t closeWorkingBytes = 0;
};

Decimated decimate(const MergedVoxel& voxel, const Params& params, bool spills = false) {
    Decimate op(params);
    FakeContext ctx;
    if (spills)
        ctx.spillHeldPayloads(kMeshPieceKind,
                              [](std::span<const std::byte> b) { return MeshPiece::decode(b); });
    StreamInfo in;
    in.name = voxel.info->voxel.name();
    in.header = voxel.info;
    op.open(in, ctx);
    SubstreamCollectingEmitter out;
    for (std::size_t k = 0; k < voxel.pieces.size(); ++k) {
        CHECK(op.workingBytes(Chunk{0, k, voxel.pieces[k]}) == 0);
        op.process(Chunk{0, k, voxel.pieces[k]}, out);
    }
    Decimated d;
    d.closeWorkingBytes = op.closeWorkingBytes();
    op.close(out);
    CHECK(out.emitted.empty());
    for (const auto& e : out.substreams) {
        CHECK(e.port == 0);
        auto [it, isNew] = d.levels.try_emplace(e.name);
        if (isNew) {
            d.order.push_back(e.name);
            it->second.info = std::dynamic_pointer_cast<const VoxelInfo>(e.header);
            REQUIRE(it->second.info);
        }
        const auto& piece = dynamic_cast<const MeshPiece&>(*e.payload);
        CHECK(&piece.info() == it->second.info.get());
        append(it->second, piece);
    }
    d.counters = out.counters;
    return d;
}

/// Every voxel decimated with `params`, made once per parameter set.
const std::vector<Decimated>& decimatedSphere(const Params& params, const std::string& key) {
    static std::map<std::string, std::vector<Decimated>> made;
    auto [it, isNew] = made.try_emplace(key);
    if (isNew)
        for (const auto& voxel : sphereVoxels()) it->second.push_back(decimate(voxel, params));
    return it->second;
}

/// With the default parameters: the full level already removes most of the smooth sphere's
/// faces, and the further levels stop near the locked seams.
const std::vector<Decimated>& defaultSphere() {
    return decimatedSphere(decimateParams(), "default");
}

/// With full_error 0: the full level is merge's mesh, and the levels reach their shares of it.
const std::vector<Decimated>& exactSphere() {
    return decimatedSphere(decimateParams({{"full_error", 0.0}}), "exact");
}

/// Edge figures of a union of voxel meshes welded by seam key (as stitch does).
struct Welded {
    std::size_t faces = 0, duplicateFaces = 0, nonManifoldEdges = 0, misorientedEdges = 0;
    std::size_t boundaryEdges = 0;
};

Welded weld(const std::vector<const LevelMesh*>& meshes) {
    std::map<std::uint64_t, std::uint32_t> bySeam;
    std::map<std::uint64_t, std::array<float, 3>> seamPosition;
    std::uint32_t next = 0;
    std::vector<std::array<std::uint32_t, 3>> faces;
    for (const LevelMesh* m : meshes) {
        std::vector<std::uint32_t> id(m->vertices.size());
        for (std::uint32_t v = 0; v < m->vertices.size(); ++v) {
            const auto seam = m->seams.find(v);
            if (seam == m->seams.end()) {
                id[v] = next++;
                continue;
            }
            const auto [it, isNew] = bySeam.try_emplace(seam->second, next);
            if (isNew) {
                ++next;
                seamPosition[seam->second] = m->vertices[v];
            } else {
                REQUIRE(seamPosition[seam->second] == m->vertices[v]);  // bit for bit
            }
            id[v] = it->second;
        }
        for (const auto& f : m->faces) faces.push_back({id[f[0]], id[f[1]], id[f[2]]});
    }
    Welded w;
    w.faces = faces.size();
    std::set<std::array<std::uint32_t, 3>> seen;
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
    for (const auto& f : faces) {
        auto sorted = f;
        std::sort(sorted.begin(), sorted.end());
        if (!seen.insert(sorted).second) ++w.duplicateFaces;
        for (int e = 0; e < 3; ++e) directed[{f[e], f[(e + 1) % 3]}] += 1;
    }
    for (const auto& [edge, count] : directed) {
        if (count > 1) ++w.misorientedEdges;
        const auto reverse = directed.find({edge.second, edge.first});
        const int opposite = reverse == directed.end() ? 0 : reverse->second;
        if (count + opposite > 2) ++w.nonManifoldEdges;
        if (opposite == 0) ++w.boundaryEdges;
    }
    return w;
}

int parity(const VoxelInfo& info) { return (info.voxel.x + info.voxel.y + info.voxel.z) % 2; }

} // namespace

TEST_CASE("decimate spec: serial, sub-streams only, levels 0.2, 0.1, 0.05, max_error, "
          "full_error a quarter of the lattice, block_faces",
          "[operators][decimate]") {
    const OperatorSpec spec = Decimate::spec();
    CHECK(spec.op == "decimate");
    CHECK(spec.concurrency == Concurrency::Serial);
    CHECK(spec.gather == Gather::PerStream);
    CHECK(spec.makesSubstreams);
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kMeshPieceKind);
    REQUIRE(spec.outputs.size() == 1);
    CHECK(spec.outputs[0].kind == kMeshPieceKind);
    const Decimate op(decimateParams());
    CHECK(op.settings().ratios == std::vector<double>{0.2, 0.1, 0.05});
    CHECK(op.settings().fullErrorM == 0.003);
    CHECK(op.settings().maxErrorM == 0.01);
    CHECK(op.levelNames() == std::vector<std::string>{"full", "20pct", "10pct", "5pct"});
    CHECK(decimateLevelName(0.025) == "2.5pct");
    CHECK(decimateLevelName(1.0) == "100pct");
}

TEST_CASE("decimate refuses ratios outside 0 < ratio <= 1, levels that do not decrease or share a name, "
          "and a full_error above max_error, naming the parameter",
          "[operators][decimate]") {
    const auto refuses = [](std::map<std::string, ParamValue> given, const std::string& param,
                            const std::string& message) {
        try {
            Decimate op(decimateParams(std::move(given)));
            FAIL("accepted");
        } catch (const ParamError& e) {
            CHECK(e.param() == param);
            CHECK_THAT(e.what(), Catch::Contains(message));
        }
    };
    refuses({{"levels", std::vector<double>{0.2, 0}}}, "levels",
            "every level must be a share of the full level's faces in (0, 1], got [0.2, 0] "
            "(level 2)");
    refuses({{"levels", std::vector<double>{1.5}}}, "levels", "in (0, 1], got [1.5]");
    refuses({{"levels", std::vector<double>{-0.1}}}, "levels", "in (0, 1], got [-0.1]");
    refuses({{"levels", std::vector<double>{0.1, 0.2}}}, "levels",
            "must be strictly decreasing, each level made from the one before, e.g. [0.2, 0.1, "
            "0.05], got [0.1, 0.2]");
    refuses({{"levels", std::vector<double>{0.1, 0.1}}}, "levels", "strictly decreasing");
    refuses({{"levels", std::vector<double>{0.12345671, 0.1234567}}}, "levels",
            "are both named '12.3457pct'");
    refuses({{"full_error", 0.02}}, "full_error", "must be at most max_error (0.01 m), got 0.02 m");
    // Negative errors are refused by the spec's ranges when the graph loads.
    for (const auto& p : Decimate::spec().params)
        if (p.name == "max_error" || p.name == "full_error") CHECK(p.min == 0.0);
    // No levels beyond full is fine: the full level alone.
    CHECK(Decimate(decimateParams({{"levels", std::vector<double>{}}})).levelNames() ==
          std::vector<std::string>{"full"});
}

TEST_CASE("decimate refuses streams that are not merge's: per-scan meshes and levels",
          "[operators][decimate]") {
    Decimate op(decimateParams());
    FakeContext ctx;
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "s1";
    auto shard = std::make_shared<VoxelInfo>();
    shard->scan = scan;
    StreamInfo in;
    in.name = "s1/voxel_0_0_0";
    in.header = shard;
    CHECK_THROWS_WITH(op.open(in, ctx), "stream 's1/voxel_0_0_0' is the mesh of scan 's1' in "
                                        "voxel_0_0_0; decimate takes merge output, one mesh per "
                                        "voxel, not per-scan meshes");
    auto level = std::make_shared<VoxelInfo>();
    level->level = "5pct";
    in.name = "voxel_0_0_0/5pct";
    in.header = level;
    CHECK_THROWS_WITH(op.open(in, ctx), Catch::Contains("is already level '5pct' of voxel_0_0_0"));
}

TEST_CASE("merge's voxel meshes keep every seam vertex on their border, which is what "
          "meshoptimizer's LockBorder keeps in place",
          "[operators][decimate]") {
    for (const auto& voxel : sphereVoxels()) {
        const LevelMesh mesh = mergedMesh(voxel);
        INFO(voxel.info->voxel.name() << ": " << mesh.faces.size() << " faces, "
                                      << mesh.seams.size() << " seams");
        REQUIRE(mesh.faces.size() > 20000);
        REQUIRE(mesh.seams.size() > 300);
        std::set<std::pair<std::uint32_t, std::uint32_t>> directed;
        for (const auto& f : mesh.faces)
            for (int e = 0; e < 3; ++e) directed.insert({f[e], f[(e + 1) % 3]});
        std::set<std::uint32_t> border;
        for (const auto& [a, b] : directed)
            if (!directed.count({b, a})) border.insert({a, b});
        for (const auto& [vertex, key] : mesh.seams) CHECK(border.count(vertex) == 1);
    }
}

TEST_CASE("decimate sends one sub-stream per level, full first, each with the level's name and "
          "error in its header and about its share of the full level's faces",
          "[operators][decimate]") {
    const auto& sphere = exactSphere();
    for (std::size_t v = 0; v < sphere.size(); ++v) {
        const Decimated& d = sphere[v];
        const LevelMesh input = mergedMesh(sphereVoxels()[v]);
        INFO(input.info->voxel.name());
        REQUIRE(d.order == std::vector<std::string>{"full", "20pct", "10pct", "5pct"});
        const std::size_t fullFaces = d.levels.at("full").faces.size();
        CHECK(d.levels.at("full").vertices == input.vertices);  // merge's mesh as it is
        CHECK(d.levels.at("full").faces == input.faces);
        double previousError = 0;
        for (const auto& [name, ratio] : std::vector<std::pair<std::string, double>>{
                 {"full", 1.0}, {"20pct", 0.2}, {"10pct", 0.1}, {"5pct", 0.05}}) {
            const LevelMesh& level = d.levels.at(name);
            INFO(name << ": " << level.faces.size() << " faces, error " << level.info->levelErrorM);
            CHECK(level.info->level == name);
            CHECK(level.info->voxel == input.info->voxel);
            CHECK(level.info->scans == input.info->scans);
            CHECK(level.info->levelErrorM <= 0.01);
            CHECK(level.info->levelErrorM >= previousError);
            previousError = level.info->levelErrorM;
            CHECK(d.counters.at(name + "_max_error_um") <= 10000);
            if (name == "full") continue;
            const double target = ratio * double(fullFaces);
            CHECK(double(level.faces.size()) <= target);
            CHECK(double(level.faces.size()) >= 0.9 * target);
        }
        CHECK(d.counters.at("full_faces_in") == input.faces.size());
        CHECK(d.counters.at("full_faces_out") == fullFaces);
        CHECK(d.counters.at("20pct_faces_in") == fullFaces);
        CHECK(d.counters.at("5pct_faces_out") == d.levels.at("5pct").faces.size());
        CHECK(d.counters.at("full_removed_faces") == 0);
        CHECK(d.counters.at("blocks") == 1);
        CHECK(d.counters.count("voxels_in_blocks") == 0);
        CHECK(d.counters.count("unsimplified_blocks") == 0);
        CHECK(d.counters.at("locked_vertices") < input.vertices.size() / 20);
        CHECK(d.closeWorkingBytes > meshoptSimplifyBytes(input.vertices.size(),
                                                         input.faces.size()));
    }
}

TEST_CASE("decimate's full level, at a quarter of the lattice spacing, removes most of the "
          "marching-tetrahedra triangles of a smooth surface, and counts them",
          "[operators][decimate]") {
    const auto& sphere = defaultSphere();
    for (std::size_t v = 0; v < sphere.size(); ++v) {
        const Decimated& d = sphere[v];
        const std::size_t in = mergedMesh(sphereVoxels()[v]).faces.size();
        const std::size_t full = d.levels.at("full").faces.size();
        INFO(d.levels.at("full").info->voxel.name() << ": " << in << " faces, full " << full);
        CHECK(d.levels.at("full").info->levelErrorM <= 0.003);
        CHECK(d.counters.at("full_faces_in") == in);
        CHECK(d.counters.at("full_removed_faces") == in - full);
        CHECK(full < in / 10);
        for (const auto& name : {"20pct", "10pct", "5pct"}) {
            CHECK(d.levels.at(name).faces.size() <= full);
            CHECK(d.levels.at(name).info->levelErrorM <= 0.01);
        }
    }
}

TEST_CASE("decimate keeps every seam vertex of a voxel, at bit-identical positions, in every "
          "level",
          "[operators][decimate]") {
    const bool isExact = GENERATE(false, true);
    const auto& sphere = isExact ? exactSphere() : defaultSphere();
    for (std::size_t v = 0; v < sphere.size(); ++v) {
        const LevelMesh input = mergedMesh(sphereVoxels()[v]);
        std::map<std::uint64_t, std::array<float, 3>> seams;
        for (const auto& [vertex, key] : input.seams) seams[key] = input.vertices[vertex];
        for (const auto& [name, level] : sphere[v].levels) {
            INFO(input.info->voxel.name() << " " << name);
            std::map<std::uint64_t, std::array<float, 3>> kept;
            for (const auto& [vertex, key] : level.seams) kept[key] = level.vertices[vertex];
            CHECK(kept == seams);
        }
    }
}

TEST_CASE("decimate: every checkerboard mix of levels welds by seam keys into a closed manifold "
          "sphere, as the full levels do",
          "[operators][decimate][cracks]") {
    const bool isExact = GENERATE(false, true);
    INFO((isExact ? "full_error 0" : "default parameters"));
    const auto& sphere = isExact ? exactSphere() : defaultSphere();
    std::vector<const LevelMesh*> full;
    for (const auto& d : sphere) full.push_back(&d.levels.at("full"));
    const Welded reference = weld(full);
    CHECK(reference.boundaryEdges == 0);
    CHECK(reference.nonManifoldEdges == 0);
    const std::vector<std::string> names{"full", "20pct", "10pct", "5pct"};
    for (const auto& even : names)
        for (const auto& odd : names) {
            std::vector<const LevelMesh*> mix;
            for (const auto& d : sphere)
                mix.push_back(&d.levels.at(parity(*d.levels.at("full").info) ? odd : even));
            const Welded w = weld(mix);
            INFO("even voxels " << even << ", odd ones " << odd << ": " << w.faces << " faces");
            CHECK(w.boundaryEdges <= reference.boundaryEdges);
            CHECK(w.duplicateFaces == 0);
            CHECK(w.nonManifoldEdges == 0);
            CHECK(w.misorientedEdges == 0);
        }
}

TEST_CASE("decimate in sub-blocks (a tiny block_faces) still welds into a closed manifold at "
          "every mix of levels, each voxel's level whole inside",
          "[operators][decimate][cracks]") {
    const auto& blocks = decimatedSphere(
        decimateParams({{"block_faces", std::int64_t{10000}}, {"full_error", 0.0}}), "blocks");
    for (const auto& d : blocks) {
        CHECK(d.counters.at("blocks") == 8);  // ~68,000 faces halved three times
        CHECK(d.counters.at("voxels_in_blocks") == 1);
        // The cuts are locked like borders: blocks this small keep many of their vertices at
        // the coarsest level.
        const double target = 0.05 * double(d.levels.at("full").faces.size());
        CHECK(double(d.levels.at("5pct").faces.size()) <= 2 * target);
        // Inside a voxel the blocks share their cut vertices: its only border is its seams.
        for (const auto& [name, level] : d.levels) {
            std::set<std::pair<std::uint32_t, std::uint32_t>> directed;
            for (const auto& f : level.faces)
                for (int e = 0; e < 3; ++e) directed.insert({f[e], f[(e + 1) % 3]});
            std::size_t inner = 0;
            for (const auto& [a, b] : directed)
                if (!directed.count({b, a}) && !(level.seams.count(a) && level.seams.count(b)))
                    ++inner;
            INFO(level.info->voxel.name() << " " << name);
            CHECK(inner == 0);
        }
    }
    const std::vector<std::string> names{"full", "20pct", "5pct"};
    for (const auto& even : names)
        for (const auto& odd : names) {
            std::vector<const LevelMesh*> mix;
            for (const auto& d : blocks)
                mix.push_back(&d.levels.at(parity(*d.levels.at("full").info) ? odd : even));
            const Welded w = weld(mix);
            INFO("even voxels " << even << ", odd ones " << odd);
            CHECK(w.boundaryEdges == 0);
            CHECK(w.duplicateFaces == 0);
            CHECK(w.nonManifoldEdges == 0);
            CHECK(w.misorientedEdges == 0);
        }
}

TEST_CASE("decimate gives the same pieces whether its held pieces stayed in memory or spilled",
          "[operators][decimate][determinism]") {
    const MergedVoxel& voxel = sphereVoxels()[5];
    const Decimated inMemory = defaultSphere()[5];
    const Decimated spilled = decimate(voxel, decimateParams(), true);
    REQUIRE(spilled.order == inMemory.order);
    for (const auto& name : inMemory.order)
        CHECK(spilled.levels.at(name).bytes == inMemory.levels.at(name).bytes);
}

TEST_CASE("decimate refuses a piece that does not continue the voxel's ranks and a face naming "
          "a vertex that never arrived",
          "[operators][decimate]") {
    auto info = std::make_shared<VoxelInfo>();
    info->voxel = {2, 0, 1};
    StreamInfo in;
    in.name = "voxel_2_0_1";
    in.header = info;
    FakeContext ctx;
    SubstreamCollectingEmitter out;
    {
        Decimate op(decimateParams());
        op.open(in, ctx);
        const auto piece = std::make_shared<MeshPiece>(
            info, 0, std::vector<std::array<float, 3>>{{0, 0, 0}, {1, 0, 0}},
            std::vector<std::array<std::uint32_t, 3>>{{0, 1, 2}});
        op.process(Chunk{0, 0, piece}, out);
        CHECK_THROWS_AS(op.process(Chunk{0, 1, piece}, out), std::logic_error);
        CHECK_THROWS_WITH(op.close(out), "voxel_2_0_1: face 0 names vertex 2 but the mesh has 2 "
                                         "vertices");
    }
    CHECK(out.substreams.empty());
}

TEST_CASE("decimate is registered, and its sub-streams decode through the registry's codecs",
          "[operators][decimate]") {
    Registry registry;
    registerAllOperators(registry);
    REQUIRE(registry.find("decimate") != nullptr);
    const LevelMesh& level = defaultSphere()[0].levels.at("10pct");
    const auto back = registry.codecs().decode(kMeshPieceKind, level.bytes.front());
    const auto& piece = dynamic_cast<const MeshPiece&>(*back);
    CHECK(piece.info().level == "10pct");
    CHECK(piece.info().levelErrorM == level.info->levelErrorM);
}
