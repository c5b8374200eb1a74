// The one number parser of the command line (sparse/number_list.h).
#include <gtest/gtest.h>

#include "sparse/errors.h"
#include "sparse/number_list.h"

namespace svi {
namespace {

TEST(NumberList, ParsesExactlyTheCount) {
    EXPECT_EQ(sparse::parseNumbers<3>("1,-2.5,3e2", "--eye"), (std::array<double, 3>{1, -2.5, 300}));
    EXPECT_EQ(sparse::parseNumbers<3>(" 1 , +2,3 ", "--eye"), (std::array<double, 3>{1, 2, 3}));
    EXPECT_EQ(sparse::parseNumber("0.015625", "--step"), 0.015625);
    EXPECT_EQ(sparse::parseNumberList("4", 1, "--x"), std::vector<double>{4});
}

TEST(NumberList, RefusesGarbageNamingTheField) {
    struct Case {
        const char* text;
        size_t count;
        const char* mention;
    };
    const Case cases[] = {
        {"0.25abc,0.75,0.35,32", 4, "'0.25abc' is not a number"},
        {"0.25abc", 4, "expected 4 comma-separated numbers (ka,kd,ks,shininess), got 1"},
        {"1,2,3,4,5", 4, "got 5"},
        {"1,,3,4", 4, "number 2 is empty"},
        {"1,2,3,", 4, "number 4 is empty"},
        {"", 4, "got 1"},
        {"nan,1,1,1", 4, "not a finite number"},
        {"1,inf,1,1", 4, "not a finite number"},
        {"1,1,-inf,1", 4, "not a finite number"},
        {"1,1,1,1e999", 4, "out of range"},
        {"1,1,1,0x10", 4, "'0x10' is not a number"},
        {"1,1,1,1 2", 4, "is not a number"},
        {"1,1,1,+-2", 4, "is not a number"},
        {"1,1,1,--2", 4, "is not a number"},
        {"1,1,1,+", 4, "is not a number"},
    };
    for (const auto& c : cases) {
        try {
            sparse::parseNumberList(c.text, c.count, "--material", "ka,kd,ks,shininess");
            ADD_FAILURE() << "accepted: '" << c.text << "'";
        } catch (const InputError& e) {
            EXPECT_EQ(e.field(), "--material") << c.text;
            EXPECT_NE(std::string(e.what()).find(c.mention), std::string::npos) << c.text << " -> " << e.what();
            EXPECT_EQ(std::string(e.what()).rfind("--material: ", 0), 0u) << e.what();
        }
    }
    for (const char* bad : {"", " ", "1x", "x1", "nan", "-inf", "1e400", "1.5.2", "0x1p3"})
        EXPECT_THROW(sparse::parseNumber(bad, "--step"), InputError) << bad;
}

}  // namespace
}  // namespace svi
