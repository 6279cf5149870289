#include "util/options_io.h"

#include <gtest/gtest.h>

#include "util/check.h"

namespace reefmesh {
namespace {

enum class Color { kRed, kGreen };
constexpr std::array<EnumName<Color>, 2> kColorNames{{{Color::kRed, "red"}, {Color::kGreen, "green"}}};
constexpr std::span<const EnumName<Color>> EnumNames(Color) { return kColorNames; }

struct Inner {
  int count = 3;
  std::array<int, 2> size = {1, 2};
  template <typename V>
  void Visit(V& v) {
    v("count", count);
    v("size", size);
  }
};
struct Outer {
  double scale = 1.5;
  bool flag = false;
  Color color = Color::kRed;
  std::string name = "x";
  Inner inner;
  template <typename V>
  void Visit(V& v) {
    v("scale", scale);
    v("flag", flag);
    v("color", color);
    v("name", name);
    v("inner", inner);
  }
};

TEST(OptionsIoTest, ReadsNestedValuesAndKeepsDefaults) {
  Outer o;
  ReadOptions(YAML::Load("{scale: 2.5, color: green, inner: {size: [4, 5]}}"), "", o);
  EXPECT_DOUBLE_EQ(o.scale, 2.5);
  EXPECT_EQ(o.color, Color::kGreen);
  EXPECT_EQ(o.inner.size[0], 4);
  EXPECT_EQ(o.inner.size[1], 5);
  EXPECT_EQ(o.inner.count, 3);
  EXPECT_FALSE(o.flag);
}

TEST(OptionsIoTest, UnknownKeyAndBadValuesAreNamed) {
  Outer o;
  try {
    ReadOptions(YAML::Load("{inner: {cont: 2}}"), "sec", o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sec.inner.cont"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ReadOptions(YAML::Load("{color: blue}"), "", o), InputError);
  EXPECT_THROW(ReadOptions(YAML::Load("{flag: maybe}"), "", o), InputError);
  EXPECT_THROW(ReadOptions(YAML::Load("{inner: 3}"), "", o), InputError);
  EXPECT_THROW(ReadOptions(YAML::Load("{inner: {count: 2.5}}"), "", o), InputError);
}

TEST(OptionsIoTest, JsonAndKeysFollowVisit) {
  const nlohmann::json j = OptionsToJson(Outer{});
  EXPECT_EQ(j["color"], "red");
  EXPECT_EQ(j["inner"]["size"][1], 2);
  const auto keys = OptionKeys(Outer{});
  EXPECT_EQ(keys.size(), 6u);
  EXPECT_EQ(keys.back(), "inner.size");
}

TEST(OptionsIoTest, ApplyOverrideBuildsPath) {
  YAML::Node root;
  ApplyOverride(root, "a.b.c=[1, 2]");
  ApplyOverride(root, "a.d=text");
  EXPECT_EQ(root["a"]["b"]["c"][1].as<int>(), 2);
  EXPECT_EQ(root["a"]["d"].as<std::string>(), "text");
  EXPECT_THROW(ApplyOverride(root, "novalue"), InputError);
  EXPECT_THROW(ApplyOverride(root, "a..b=1"), InputError);
  EXPECT_THROW(ApplyOverride(root, "a.d.e=1"), InputError);  // a.d is a value, not a section
}

TEST(CheckTest, MessagesNameKeyAndValue) {
  EXPECT_TRUE(CheckRange("x", 0.5, 0.0, 1.0).ok());
  EXPECT_EQ(CheckRange("x", 2.0, 0.0, 1.0).message(), "x = 2: must be in [0, 1]");
  EXPECT_FALSE(CheckRange("x", std::nan(""), 0.0, 1.0).ok());
  EXPECT_EQ(CheckPositive("f", 0).message(), "f = 0: must be > 0");
  EXPECT_EQ(FirstError({Status::Ok(), Status::Invalid("a"), Status::Invalid("b")}).message(), "a");
}

}  // namespace
}  // namespace reefmesh
