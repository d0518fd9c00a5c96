/// @file
/// @brief The registration list: every operator is there once, its spec is well-formed, and the
/// codecs round-trip the payloads operators exchange.
#include "engine/registry.h"
#include "operators/all_operators.h"
#include "operators/range_image/range_image.h"

#include <catch2/catch.hpp>

#include <filesystem>
#include <set>

using namespace rf;

namespace {
const Registry& registry() {
    static const Registry r = [] {
        Registry x;
        registerAllOperators(x);
        return x;
    }();
    return r;
}
} // namespace

TEST_CASE("every registered operator has a source file named after it and a well-formed spec",
          "[operators][registry]") {
    const auto entries = registry().entries();
    REQUIRE(entries.size() >= 5);
    for (const auto* e : entries) {
        const auto& s = e->spec;
        INFO("op " << s.op);
        CHECK(std::filesystem::exists(std::filesystem::path(RANGEFLOW_SOURCE_DIR) / "operators" /
                                      (std::string(s.op) + ".cpp")));
        CHECK_FALSE(s.summary.empty());
        CHECK((e->makeSource != nullptr) != (e->makeOperator != nullptr));
        CHECK((e->makeSource != nullptr) == s.inputs.empty());
        std::set<std::string_view> names;
        for (const auto& p : s.params) {
            INFO("param " << p.name);
            CHECK(names.insert(p.name).second);
            CHECK_FALSE(p.doc.empty());
        }
        for (const auto& port : s.inputs) CHECK(registry().codecs().has(port.kind));
        for (const auto& port : s.outputs) CHECK(registry().codecs().has(port.kind));
    }
}

TEST_CASE("the image tile codec rebuilds a tile with its scan metadata and halo rows",
          "[operators][registry]") {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "scan_a";
    scan->width = 2;
    scan->height = 5;
    scan->scanner = {1.5, -2, 0.25};
    std::vector<float> xyz(3 * 2 * 4);
    for (std::size_t k = 0; k < xyz.size(); ++k) xyz[k] = static_cast<float>(k) * 0.5f;
    ImageTile tile(scan, 1, 2, 1, 1, xyz);
    std::vector<std::byte> bytes;
    tile.serialize(bytes);
    auto back = registry().codecs().decode(kImageTileKind, bytes);
    const auto& t = dynamic_cast<const ImageTile&>(*back);
    CHECK(t.firstRow() == 1);
    CHECK(t.rowCount() == 2);
    CHECK(t.haloAbove() == 1);
    CHECK(t.haloBelow() == 1);
    CHECK(t.xyz() == xyz);
    CHECK(t.scan().name == "scan_a");
    CHECK(t.scan().scanner == scan->scanner);
}
