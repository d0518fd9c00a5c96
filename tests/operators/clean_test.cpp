/// @file
/// @brief clean: spec and parameter checks; on hand-built voxel meshes (a surface over 2 × 2
/// voxels, floaters inside a voxel and across a voxel face, a voxel holding only a floater) the
/// model's components are dropped whole by triangle count and/or size, in every voxel they
/// reach; the output is valid mesh pieces per voxel sub-stream that write_ply and stitch take;
/// the same bytes when the held pieces spill; bad input refused.
#include "operators/clean.h"

#include "engine/errors.h"
#include "operators/formats/ply_format.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/stitch.h"
#include "operators/voxels/voxel_shard.h"
#include "operators/write_ply.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <map>
#include <memory>
#include <numbers>
#include <set>
#include <string>
#include <vector>

namespace {

using namespace rf;
using rf::test::FakeContext;
using rf::test::TempDir;

using Vertex = std::array<float, 3>;
using Vertices = std::vector<Vertex>;
using Faces = std::vector<std::array<std::uint32_t, 3>>;
using Triangle = std::array<Vertex, 3>;

/// The connected parts of the hand-built model.
enum Part {
    kSurface,  ///< z = 0 over all four lower voxels: 128 triangles, 32 per voxel
    kTetra,    ///< a closed tetrahedron inside voxel_0_0_0: 4 triangles, 0.433 m across
    kStrip,    ///< a strip across the x = 1 face, voxel_0_1_0 and voxel_1_1_0: 4, 0.559 m
    kSliver,   ///< a long thin quad in voxel_1_0_0: 2 triangles, 0.702 m
    kFan,      ///< a small dense fan in voxel_1_1_0: 8 triangles, 0.141 m
    kSquare,   ///< the only mesh of voxel_0_0_1: 2 triangles, 0.283 m
    kParts
};
constexpr std::array<std::uint64_t, kParts> kTriangles = {128, 4, 4, 2, 8, 2};

/// Inner voxel faces of the 2 × 2 × 2 grid of 1 m voxels from the origin.
bool isOnSeam(const Vertex& p) { return p[0] == 1.0f || p[1] == 1.0f || p[2] == 1.0f; }

/// A lattice-edge key stand-in: the same for the same position in every voxel.
std::uint64_t keyOf(const Vertex& p) {
    std::uint64_t key = 1;
    for (float c : p) key = key * 1000 + static_cast<std::uint64_t>(std::lround(c * 100));
    return key;
}

std::shared_ptr<const VoxelInfo> mergedVoxel(VoxelKey key) {
    auto info = std::make_shared<VoxelInfo>();
    info->voxel = key;
    info->scans = {"s1", "s2"};
    for (std::size_t a = 0; a < 3; ++a) {
        const int k = a == 0 ? key.x : a == 1 ? key.y : key.z;
        info->ownBox.min[a] = k;
        info->ownBox.max[a] = k + 1;
        info->extendedBox.min[a] = k - 0.1;
        info->extendedBox.max[a] = k + 1.1;
    }
    return info;
}

/// One voxel's mesh, built face by face, and cut into pieces where cut() was called.
struct HandVoxel {
    std::shared_ptr<const VoxelInfo> info;
    Vertices vertices;
    Faces faces;
    std::vector<Part> faceParts;
    std::vector<std::pair<std::uint32_t, std::uint64_t>> seams;  ///< (rank, key)
    std::vector<std::uint32_t> cuts{0};
    std::map<Vertex, std::uint32_t> rankOf;

    explicit HandVoxel(VoxelKey key) : info(mergedVoxel(key)) {}

    std::uint32_t vertex(const Vertex& p) {
        const auto [it, isNew] = rankOf.try_emplace(p, static_cast<std::uint32_t>(vertices.size()));
        if (isNew) {
            vertices.push_back(p);
            if (isOnSeam(p)) seams.emplace_back(it->second, keyOf(p));
        }
        return it->second;
    }
    void triangle(const Vertex& a, const Vertex& b, const Vertex& c, Part part) {
        faces.push_back({vertex(a), vertex(b), vertex(c)});
        faceParts.push_back(part);
    }
    void quad(const Vertex& a, const Vertex& b, const Vertex& c, const Vertex& d, Part part) {
        triangle(a, b, c, part);
        triangle(a, c, d, part);
    }
    void cut() { cuts.push_back(static_cast<std::uint32_t>(vertices.size())); }
    /// Surface cells (0.25 m) of rows [j0, j1) of this voxel.
    void surfaceRows(int j0, int j1) {
        const float x = static_cast<float>(info->voxel.x), y = static_cast<float>(info->voxel.y);
        for (int j = j0; j < j1; ++j)
            for (int i = 0; i < 4; ++i) {
                const float x0 = x + 0.25f * float(i), x1 = x0 + 0.25f;
                const float y0 = y + 0.25f * float(j), y1 = y0 + 0.25f;
                quad({x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}, kSurface);
            }
    }

    /// The pieces: a new one at each cut; a face goes with its highest rank, so faces of later
    /// pieces name vertices of earlier ones.
    std::vector<PayloadPtr> pieces() const {
        std::vector<std::uint32_t> ends(cuts.begin() + 1, cuts.end());
        ends.push_back(static_cast<std::uint32_t>(vertices.size()));
        std::vector<PayloadPtr> out;
        for (std::size_t p = 0; p < cuts.size(); ++p) {
            Vertices own(vertices.begin() + cuts[p], vertices.begin() + ends[p]);
            Faces ownFaces;
            for (const auto& f : faces) {
                const std::uint32_t top = std::max({f[0], f[1], f[2]});
                if (top >= cuts[p] && top < ends[p]) ownFaces.push_back(f);
            }
            std::vector<SeamVertex> ownSeams;
            for (const auto& [rank, key] : seams)
                if (rank >= cuts[p] && rank < ends[p]) ownSeams.push_back({rank - cuts[p], key});
            out.push_back(std::make_shared<MeshPiece>(info, cuts[p], std::move(own),
                                                      std::move(ownFaces), std::move(ownSeams)));
        }
        return out;
    }
};

/// The model, voxels in the order the gather brings them (by name).
std::vector<HandVoxel> handModel() {
    HandVoxel v000({0, 0, 0}), v001({0, 0, 1}), v010({0, 1, 0}), v100({1, 0, 0}), v110({1, 1, 0});
    v000.surfaceRows(0, 2);
    v000.cut();
    const Vertex t0{0.25f, 0.25f, 0.5f}, t1{0.5f, 0.25f, 0.5f}, t2{0.25f, 0.5f, 0.5f},
        t3{0.25f, 0.25f, 0.75f};
    v000.triangle(t0, t2, t1, kTetra);
    v000.triangle(t0, t1, t3, kTetra);
    v000.triangle(t1, t2, t3, kTetra);
    v000.triangle(t2, t0, t3, kTetra);
    v000.cut();
    v000.surfaceRows(2, 4);  // its first faces name vertices of the first piece

    v001.quad({0.2f, 0.2f, 1.5f}, {0.4f, 0.2f, 1.5f}, {0.4f, 0.4f, 1.5f}, {0.2f, 0.4f, 1.5f},
              kSquare);

    v010.surfaceRows(0, 4);
    v010.cut();
    v010.quad({0.75f, 1.5f, 0.5f}, {1, 1.5f, 0.5f}, {1, 1.75f, 0.5f}, {0.75f, 1.75f, 0.5f}, kStrip);

    v100.quad({1.2f, 0.4f, 0.3f}, {1.9f, 0.4f, 0.3f}, {1.9f, 0.45f, 0.3f}, {1.2f, 0.45f, 0.3f},
              kSliver);
    v100.cut();
    v100.surfaceRows(0, 4);

    v110.surfaceRows(0, 2);
    v110.cut();
    v110.quad({1, 1.5f, 0.5f}, {1.25f, 1.5f, 0.5f}, {1.25f, 1.75f, 0.5f}, {1, 1.75f, 0.5f}, kStrip);
    const Vertex centre{1.5f, 1.5f, 0.25f};
    for (int k = 0; k < 8; ++k) {
        const auto at = [&](int s) {
            const double angle = 0.25 * std::numbers::pi * s;
            return Vertex{1.5f + 0.05f * float(std::cos(angle)),
                          1.5f + 0.05f * float(std::sin(angle)), 0.25f};
        };
        v110.triangle(centre, at(k), at(k + 1 == 8 ? 0 : k + 1), kFan);
    }
    v110.cut();
    v110.surfaceRows(2, 4);
    return {v000, v001, v010, v100, v110};
}

StreamInfo gathered(const std::vector<HandVoxel>& voxels) {
    StreamInfo stream;
    stream.name = "all";
    for (const auto& v : voxels) {
        stream.memberNames.push_back(v.info->voxel.name());
        stream.memberHeaders.push_back(v.info);
    }
    stream.header = stream.memberHeaders.front();
    return stream;
}

Params cleanParams(std::int64_t minTriangles, double minDiameter) {
    Params params;
    params.set("min_triangles", minTriangles);
    params.set("min_diameter", minDiameter);
    return params;
}

struct Emission {
    std::string name;
    PayloadPtr header;
    PayloadPtr payload;
};

/// Records sub-stream emissions in order, and counters.
class SubstreamRecorder final : public Emitter {
public:
    void emit(PayloadPtr payload) override { mainStream.push_back(std::move(payload)); }
    void emitToSubstreamOn(std::size_t port, const std::string& name, PayloadPtr header,
                           PayloadPtr payload) override {
        CHECK(port == 0);
        substreams.push_back({name, std::move(header), std::move(payload)});
    }
    void count(std::string_view counter, std::uint64_t n) override {
        counters[std::string(counter)] += n;
    }

    std::vector<PayloadPtr> mainStream;
    std::vector<Emission> substreams;
    std::map<std::string, std::uint64_t> counters;
};

SubstreamRecorder runClean(const std::vector<HandVoxel>& voxels, std::int64_t minTriangles,
                           double minDiameter, bool spills = false) {
    FakeContext ctx;
    if (spills) ctx.spillHeldPayloads(kMeshPieceKind, &MeshPiece::decode);
    Clean op(cleanParams(minTriangles, minDiameter));
    op.open(gathered(voxels), ctx);
    SubstreamRecorder out;
    std::uint64_t seq = 0;
    for (const auto& voxel : voxels)
        for (PayloadPtr piece : voxel.pieces()) op.process(Chunk{0, seq++, std::move(piece)}, out);
    op.close(out);
    CHECK(out.mainStream.empty());
    // Every piece held once: read in place to label its voxel again, then popped.
    CHECK(ctx.holdCounts().buffers == 1);
    CHECK(ctx.holdCounts().pushes == ctx.holdCounts().pops);
    return out;
}

bool isSameBits(const Vertex& a, const Vertex& b) {
    for (std::size_t k = 0; k < 3; ++k)
        if (std::bit_cast<std::uint32_t>(a[k]) != std::bit_cast<std::uint32_t>(b[k])) return false;
    return true;
}

/// A voxel's output, checked piece by piece to be a valid merged voxel mesh: each piece's
/// firstVertex continues the ranks, faces name only ranks sent so far, every vertex is named by
/// a face, and every seam vertex is on a seam with its position's key.
struct VoxelOutput {
    Vertices vertices;
    std::vector<Triangle> triangles;
    std::map<std::uint64_t, Vertex> seams;
};

std::map<std::string, VoxelOutput> checkedOutput(const SubstreamRecorder& out) {
    std::map<std::string, VoxelOutput> voxels;
    std::string previous;
    for (const Emission& e : out.substreams) {
        INFO("sub-stream " << e.name);
        if (e.name != previous) {
            CHECK(voxels.count(e.name) == 0);  // one voxel's pieces come together
            CHECK(e.name > previous);          // in the gather's (name) order
            previous = e.name;
        }
        VoxelOutput& voxel = voxels[e.name];
        const auto* header = dynamic_cast<const VoxelInfo*>(e.header.get());
        REQUIRE(header != nullptr);
        CHECK(header->isMerged());
        CHECK(header->voxel.name() == e.name);
        const auto& piece = dynamic_cast<const MeshPiece&>(*e.payload);
        CHECK(piece.info().voxel.name() == e.name);
        CHECK(piece.firstVertex() == voxel.vertices.size());
        CHECK((!piece.vertices().empty() || !piece.faces().empty()));
        voxel.vertices.insert(voxel.vertices.end(), piece.vertices().begin(),
                              piece.vertices().end());
        for (const auto& f : piece.faces()) {
            for (std::uint32_t rank : f) REQUIRE(rank < voxel.vertices.size());
            voxel.triangles.push_back(
                {voxel.vertices[f[0]], voxel.vertices[f[1]], voxel.vertices[f[2]]});
        }
        for (const SeamVertex& s : piece.seams()) {
            REQUIRE(s.vertex < piece.vertices().size());
            const Vertex& p = piece.vertices()[s.vertex];
            CHECK(isOnSeam(p));
            CHECK(s.key == keyOf(p));
            CHECK(voxel.seams.emplace(s.key, p).second);
        }
    }
    for (auto& [name, voxel] : voxels) {
        INFO(name);
        std::set<Vertex> named;
        for (const auto& t : voxel.triangles) named.insert(t.begin(), t.end());
        CHECK(named.size() == voxel.vertices.size());
        // Every vertex on a seam is listed as one.
        std::size_t onSeam = 0;
        for (const auto& v : voxel.vertices) onSeam += isOnSeam(v) ? 1 : 0;
        CHECK(voxel.seams.size() == onSeam);
    }
    return voxels;
}

/// What clean must leave of `voxel`: its faces of parts not in `dropped`, in order.
std::vector<Triangle> keptTriangles(const HandVoxel& voxel, const std::set<Part>& dropped) {
    std::vector<Triangle> out;
    for (std::size_t f = 0; f < voxel.faces.size(); ++f)
        if (!dropped.count(voxel.faceParts[f]))
            out.push_back({voxel.vertices[voxel.faces[f][0]], voxel.vertices[voxel.faces[f][1]],
                           voxel.vertices[voxel.faces[f][2]]});
    return out;
}

/// Each emission's sub-stream name and serialized piece.
std::vector<std::pair<std::string, std::vector<std::byte>>> bytesOf(const SubstreamRecorder& out) {
    std::vector<std::pair<std::string, std::vector<std::byte>>> bytes;
    for (const Emission& e : out.substreams) {
        bytes.emplace_back(e.name, std::vector<std::byte>());
        e.payload->serialize(bytes.back().second);
    }
    return bytes;
}

} // namespace

TEST_CASE("clean spec: one serial mesh input gathered whole, sub-streams of mesh pieces out, "
          "min_triangles 100 and min_diameter off by default",
          "[operators][clean]") {
    const OperatorSpec spec = Clean::spec();
    CHECK(spec.op == "clean");
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kMeshPieceKind);
    REQUIRE(spec.outputs.size() == 1);
    CHECK(spec.outputs[0].kind == kMeshPieceKind);
    CHECK(spec.concurrency == Concurrency::Serial);
    CHECK(spec.gather == Gather::All);
    CHECK(spec.makesSubstreams);
    REQUIRE(spec.params.size() == 2);
    CHECK(spec.params[0].name == "min_triangles");
    CHECK(spec.params[0].defaultValue == ParamValue{std::int64_t{100}});
    CHECK(spec.params[0].min == 0.0);
    CHECK(spec.params[1].name == "min_diameter");
    CHECK(spec.params[1].defaultValue == ParamValue{0.0});
    CHECK(spec.params[1].min == 0.0);
}

TEST_CASE("clean refuses a negative min_triangles or min_diameter, naming the parameter",
          "[operators][clean]") {
    try {
        Clean op(cleanParams(-1, 0.0));
        FAIL("min_triangles -1 was accepted");
    } catch (const ParamError& e) {
        CHECK(e.param() == "min_triangles");
        CHECK_THAT(e.what(), Catch::Contains("must be >= 0 (0 turns the triangle count check "
                                             "off), got -1"));
    }
    for (const double bad : {-0.01, std::nan("")}) {
        try {
            Clean op(cleanParams(10, bad));
            FAIL("min_diameter " << bad << " was accepted");
        } catch (const ParamError& e) {
            CHECK(e.param() == "min_diameter");
            CHECK_THAT(e.what(), Catch::Contains("must be >= 0 m (0 turns the size check off)"));
        }
    }
    CHECK(Clean(cleanParams(0, 0.0)).settings().minTriangles == 0);
    CHECK(Clean(cleanParams(7, 0.25)).settings().minDiameter == 0.25);
}

TEST_CASE("clean drops the model's components, not the voxels': a surface over four voxels is "
          "kept, floaters go whole, in every voxel they reach",
          "[operators][clean]") {
    struct Case {
        std::int64_t minTriangles;
        double minDiameter;
        std::set<Part> dropped;
    };
    const Case c = GENERATE(
        // Each voxel's part of the surface has 32 triangles, the surface 128.
        Case{50, 0.0, {kTetra, kStrip, kSliver, kFan, kSquare}},
        Case{5, 0.0, {kTetra, kStrip, kSliver, kSquare}},
        Case{0, 0.5, {kTetra, kFan, kSquare}},
        // Either check drops: the union of the two above.
        Case{5, 0.5, {kTetra, kStrip, kSliver, kFan, kSquare}},
        Case{0, 0.0, {}},
        Case{0, 3.0, {kTetra, kStrip, kSliver, kFan, kSquare, kSurface}});
    INFO("min_triangles " << c.minTriangles << ", min_diameter " << c.minDiameter);
    const std::vector<HandVoxel> model = handModel();
    const SubstreamRecorder out = runClean(model, c.minTriangles, c.minDiameter);
    const auto voxels = checkedOutput(out);

    std::uint64_t facesDropped = 0, facesKept = 0, verticesDropped = 0, emptied = 0;
    for (const HandVoxel& voxel : model) {
        const std::string name = voxel.info->voxel.name();
        INFO(name);
        const auto kept = keptTriangles(voxel, c.dropped);
        facesKept += kept.size();
        facesDropped += voxel.faces.size() - kept.size();
        std::set<Vertex> used;
        for (const auto& t : kept) used.insert(t.begin(), t.end());
        verticesDropped += voxel.vertices.size() - used.size();
        if (kept.empty()) {
            CHECK(voxels.count(name) == 0);  // a voxel left empty sends nothing
            ++emptied;
            continue;
        }
        REQUIRE(voxels.count(name) == 1);
        const VoxelOutput& got = voxels.at(name);
        CHECK(got.triangles == kept);
        // The kept vertices in their input order: renumbered, never reordered.
        Vertices order;
        for (const auto& v : voxel.vertices)
            if (used.count(v)) order.push_back(v);
        CHECK(got.vertices == order);
    }
    // A seam vertex kept in one voxel is kept, bit-identical, in every voxel that has it.
    std::map<std::uint64_t, std::pair<Vertex, int>> seamKeys;
    for (const auto& [name, voxel] : voxels)
        for (const auto& [key, position] : voxel.seams) {
            auto [it, isNew] = seamKeys.try_emplace(key, position, 0);
            CHECK(isSameBits(it->second.first, position));
            ++it->second.second;
        }
    for (const auto& [key, seen] : seamKeys) {
        const Vertex& p = seen.first;
        const int voxelsWithIt = (p[0] == 1.0f ? 2 : 1) * (p[1] == 1.0f ? 2 : 1);
        CHECK(seen.second == voxelsWithIt);
    }

    CHECK(out.counters.at("components") == kParts);
    CHECK(out.counters.at("components_dropped") == c.dropped.size());
    CHECK(out.counters.at("faces_kept") == facesKept);
    CHECK(out.counters.at("faces_dropped") == facesDropped);
    CHECK(out.counters.at("vertices_dropped") == verticesDropped);
    CHECK(out.counters.at("voxels_emptied") == emptied);
    std::uint64_t expectedDropped = 0;
    for (Part p : c.dropped) expectedDropped += kTriangles[p];
    CHECK(facesDropped == expectedDropped);
}

TEST_CASE("clean with both checks off sends merge's pieces unchanged, byte for byte",
          "[operators][clean]") {
    const std::vector<HandVoxel> model = handModel();
    const SubstreamRecorder out = runClean(model, 0, 0.0);
    std::vector<std::vector<std::byte>> expected, got;
    for (const HandVoxel& voxel : model)
        for (const PayloadPtr& piece : voxel.pieces()) {
            expected.emplace_back();
            piece->serialize(expected.back());
        }
    for (const Emission& e : out.substreams) {
        got.emplace_back();
        e.payload->serialize(got.back());
    }
    CHECK(got == expected);
}

TEST_CASE("clean gives the same bytes when its held pieces spill and are read back",
          "[operators][clean]") {
    const std::vector<HandVoxel> model = handModel();
    const auto inMemory = runClean(model, 5, 0.5);
    const auto spilled = runClean(model, 5, 0.5, true);
    CHECK(bytesOf(spilled) == bytesOf(inMemory));
    CHECK(spilled.counters == inMemory.counters);
}

TEST_CASE("clean's voxel sub-streams are what write_ply writes per voxel and stitch welds into "
          "one PLY",
          "[operators][clean]") {
    TempDir dir("clean");
    const std::vector<HandVoxel> model = handModel();
    const SubstreamRecorder out = runClean(model, 5, 0.0);  // keeps the surface and the fan
    const auto voxels = checkedOutput(out);
    REQUIRE(voxels.size() == 4);  // voxel_0_0_1 held only a floater

    FakeContext ctx;
    ctx.setWorkDir(dir / "work");
    std::map<std::string, std::unique_ptr<WritePly>> writers;
    Params plyParams;
    plyParams.set("dir", (dir / "voxels").string());
    plyParams.set("ascii", false);
    plyParams.set("normals", false);
    plyParams.set("confidence", false);
    rf::test::CollectingEmitter sink;
    std::vector<std::uint64_t> seqs;
    for (const Emission& e : out.substreams) {
        auto& writer = writers[e.name];
        if (!writer) {
            writer = std::make_unique<WritePly>(plyParams);
            StreamInfo stream;
            stream.name = "all/" + e.name;
            stream.header = e.header;
            writer->open(stream, ctx);
        }
        writer->process(Chunk{0, 0, e.payload}, sink);
    }
    for (auto& [name, writer] : writers) writer->close(sink);
    for (const auto& [name, voxel] : voxels) {
        INFO(name);
        const PlyMesh mesh = readPly(dir / "voxels" / (name + ".ply"));
        CHECK(mesh.vertices == voxel.vertices);
        CHECK(mesh.faces.size() == voxel.triangles.size());
    }
    CHECK_FALSE(std::filesystem::exists(dir / "voxels" / "voxel_0_0_1.ply"));

    Params stitchParams;
    stitchParams.set("file", (dir / "model.ply").string());
    stitchParams.set("ascii", false);
    stitchParams.set("level", std::string());
    Stitch stitch(stitchParams);
    StreamInfo all;
    all.name = "all";
    for (const auto& [name, voxel] : voxels) {
        all.memberNames.push_back("all/" + name);
        for (const Emission& e : out.substreams)
            if (e.name == name) {
                all.memberHeaders.push_back(e.header);
                break;
            }
    }
    all.header = all.memberHeaders.front();
    FakeContext stitchCtx(rf::test::HoldBuffers::Forbidden);
    stitch.open(all, stitchCtx);
    rf::test::CollectingEmitter stitched;
    std::uint64_t seq = 0;
    for (const Emission& e : out.substreams) stitch.process(Chunk{0, seq++, e.payload}, stitched);
    stitch.close(stitched);
    const PlyMesh model1 = readPly(dir / "model.ply");
    std::set<Vertex> positions;
    std::size_t faces = 0;
    for (const auto& [name, voxel] : voxels) {
        positions.insert(voxel.vertices.begin(), voxel.vertices.end());
        faces += voxel.triangles.size();
    }
    CHECK(model1.faces.size() == faces);
    CHECK(faces == 128 + 8);
    // Welded: one vertex per position, the 9 × 9 surface grid and the fan's 9.
    CHECK(model1.vertices.size() == positions.size());
    CHECK(positions.size() == 81 + 9);
}

TEST_CASE("clean refuses per-scan meshes, a voxel that comes back, pieces out of order and faces "
          "naming vertices not sent",
          "[operators][clean]") {
    FakeContext ctx;
    SubstreamRecorder out;
    const auto left = mergedVoxel({0, 0, 0}), right = mergedVoxel({1, 0, 0});
    const auto square = [](const std::shared_ptr<const VoxelInfo>& info, std::uint64_t first,
                           Faces faces) {
        return std::make_shared<MeshPiece>(info, first, Vertices{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}},
                                           std::move(faces));
    };
    StreamInfo stream;
    stream.name = "all";
    stream.memberNames = {"voxel_0_0_0", "voxel_1_0_0"};
    stream.memberHeaders = {left, right};
    stream.header = left;

    SECTION("a per-scan mesh") {
        auto scan = std::make_shared<ScanInfo>();
        scan->name = "s1";
        auto shard = std::make_shared<VoxelInfo>(*left);
        shard->scan = scan;
        StreamInfo perScan = stream;
        perScan.memberHeaders[1] = shard;
        Clean op(cleanParams(10, 0));
        CHECK_THROWS_WITH(op.open(perScan, ctx),
                          Catch::Contains("stream 'voxel_1_0_0' is the mesh of scan 's1' in "
                                          "voxel_0_0_0; clean takes merge output"));
    }
    SECTION("a voxel that comes back after another") {
        Clean op(cleanParams(10, 0));
        op.open(stream, ctx);
        op.process(Chunk{0, 0, square(left, 0, {{0, 1, 2}})}, out);
        op.process(Chunk{0, 1, square(right, 0, {{0, 1, 2}})}, out);
        CHECK_THROWS_WITH(op.process(Chunk{0, 2, square(left, 0, {{0, 1, 2}})}, out),
                          Catch::Contains("piece 2 starts voxel_0_0_0 again"));
    }
    SECTION("a piece that skips vertex ranks") {
        Clean op(cleanParams(10, 0));
        op.open(stream, ctx);
        op.process(Chunk{0, 0, square(left, 0, {{0, 1, 2}})}, out);
        CHECK_THROWS_WITH(op.process(Chunk{0, 1, square(left, 5, {})}, out),
                          Catch::Contains("clean: piece 1 of voxel_0_0_0: piece starts at vertex "
                                          "rank 5 but the voxel has 3 vertices"));
    }
    SECTION("a face naming a vertex not sent") {
        Clean op(cleanParams(10, 0));
        op.open(stream, ctx);
        CHECK_THROWS_WITH(op.process(Chunk{0, 0, square(left, 0, {{0, 1, 7}})}, out),
                          Catch::Contains("face 0 names vertex rank 7 but the voxel has sent 3"));
    }
}

TEST_CASE("clean reserves for close() at least the largest voxel's labels and two pieces",
          "[operators][clean]") {
    FakeContext ctx;
    const std::vector<HandVoxel> model = handModel();
    Clean op(cleanParams(5, 0));
    op.open(gathered(model), ctx);
    SubstreamRecorder out;
    std::uint64_t seq = 0, mostVertices = 0, mostPiece = 0;
    for (const auto& voxel : model) {
        mostVertices = std::max<std::uint64_t>(mostVertices, voxel.vertices.size());
        for (PayloadPtr piece : voxel.pieces()) {
            mostPiece = std::max<std::uint64_t>(mostPiece, piece->bytes());
            const Chunk chunk{0, seq++, std::move(piece)};
            CHECK(op.workingBytes(chunk) >=
                  VoxelComponentLabeler::kBytesPerVertex *
                      dynamic_cast<const MeshPiece&>(*chunk.payload).vertices().size());
            op.process(chunk, out);
        }
    }
    CHECK(op.closeWorkingBytes() >=
          mostVertices * VoxelComponentLabeler::kBytesPerVertex + 2 * mostPiece);
    StreamInfo sized = gathered(model);
    sized.expectedPoints = 1000;
    const std::size_t bound = op.heldBytesBound(sized);
    sized.expectedPoints = 2000;
    CHECK(op.heldBytesBound(sized) > bound);
    op.close(out);
}
