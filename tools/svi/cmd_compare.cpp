// svi compare A B: whether two stores hold the same data (geometry, bricks,
// statistics, voxels). Exit 0 when equal, 1 with the first difference.
#include <cstdio>

#include "cli_common.h"
#include "sparse/store.h"

namespace svi::cli {

void addCompare(CLI::App& app, Commands& commands) {
    auto a = std::make_shared<std::string>(), b = std::make_shared<std::string>();
    auto* c = app.add_subcommand("compare", "Check that two stores hold the same data");
    c->add_option("A", *a, "First store")->required();
    c->add_option("B", *b, "Second store")->required();
    commands.push_back({c, [a, b] {
        auto sa = sparse::Store::open(*a), sb = sparse::Store::open(*b);
        if (auto diff = sparse::firstDifference(*sa, *sb)) {
            std::printf("stores differ: %s\n", diff->c_str());
            return int(kFailure);
        }
        std::printf("stores hold the same data\n");
        return int(kOk);
    }});
}

}  // namespace svi::cli
