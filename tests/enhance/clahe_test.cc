#include "enhance/clahe.h"

#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace reefmesh {
namespace {

const std::string kDir = std::string(REEFMESH_TEST_DATA_DIR) + "/clahe/";

// Reads a CSV with a header into rows of column -> value.
std::vector<std::map<std::string, std::string>> ReadCsv(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::vector<std::map<std::string, std::string>> rows;
  std::string line;
  std::vector<std::string> header;
  auto split = [](const std::string& s) {
    std::vector<std::string> out;
    std::stringstream ss(s);
    for (std::string f; std::getline(ss, f, ',');) out.push_back(f);
    if (!s.empty() && s.back() == ',') out.push_back("");
    return out;
  };
  std::getline(in, line);
  header = split(line);
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    const auto fields = split(line);
    std::map<std::string, std::string> row;
    for (size_t i = 0; i < header.size() && i < fields.size(); ++i) row[header[i]] = fields[i];
    rows.push_back(row);
  }
  return rows;
}

ClaheOptions OptionsFor(const std::map<std::string, std::string>& c) {
  ClaheOptions o;
  o.distribution = *EnumFromString<ClaheDistribution>(c.at("distribution"));
  if (!c.at("alpha").empty()) o.alpha = std::stod(c.at("alpha"));
  o.clip_limit = std::stod(c.at("clip_limit"));
  o.num_tiles = {std::stoi(c.at("tiles_rows")), std::stoi(c.at("tiles_cols"))};
  o.nbins = std::stoi(c.at("nbins"));
  o.range = *EnumFromString<ClaheRange>(c.at("range"));
  return o;
}

class ClaheReferenceTest : public ::testing::TestWithParam<std::map<std::string, std::string>> {};

TEST_P(ClaheReferenceTest, MatchesMatlabReference) {
  const auto& c = GetParam();
  const cv::Mat in = cv::imread(kDir + c.at("input_file"), cv::IMREAD_GRAYSCALE);
  const cv::Mat ref = cv::imread(kDir + c.at("output_file"), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(in.empty());
  ASSERT_FALSE(ref.empty());
  const cv::Mat out = Clahe(in, OptionsFor(c));
  ASSERT_EQ(out.size(), ref.size());
  ASSERT_EQ(out.type(), CV_8UC1);
  cv::Mat diff;
  cv::absdiff(out, ref, diff);
  double max_diff = 0;
  cv::minMaxLoc(diff, nullptr, &max_diff);
  const double identical = 1.0 - static_cast<double>(cv::countNonZero(diff)) / diff.total();
  RecordProperty("max_diff", std::to_string(max_diff));
  RecordProperty("identical", std::to_string(identical));
  std::printf("[ clahe    ] %s max_diff=%g identical=%.6f%%\n", c.at("case_id").c_str(), max_diff,
              100.0 * identical);
  EXPECT_LE(max_diff, 1.0) << c.at("case_id");
  EXPECT_GE(identical, 0.9999) << c.at("case_id");
}

INSTANTIATE_TEST_SUITE_P(AllCases, ClaheReferenceTest, ::testing::ValuesIn(ReadCsv(kDir + "cases.csv")),
                         [](const auto& info) { return info.param.at("case_id"); });

TEST(ClaheLayoutTest, MatchesReferenceDetails) {
  const auto cases = ReadCsv(kDir + "cases.csv");
  const auto details = ReadCsv(kDir + "cases_details.csv");
  ASSERT_EQ(cases.size(), details.size());
  for (size_t i = 0; i < cases.size(); ++i) {
    const auto& d = details[i];
    ASSERT_EQ(cases[i].at("case_id"), d.at("case_id"));
    const ClaheLayout L =
        ComputeClaheLayout(std::stoi(d.at("rows")), std::stoi(d.at("cols")), OptionsFor(cases[i]));
    EXPECT_EQ(L.pad_top, std::stoi(d.at("pad_top"))) << d.at("case_id");
    EXPECT_EQ(L.pad_bottom, std::stoi(d.at("pad_bottom"))) << d.at("case_id");
    EXPECT_EQ(L.pad_left, std::stoi(d.at("pad_left"))) << d.at("case_id");
    EXPECT_EQ(L.pad_right, std::stoi(d.at("pad_right"))) << d.at("case_id");
    EXPECT_EQ(L.tile_rows, std::stoi(d.at("tile_h"))) << d.at("case_id");
    EXPECT_EQ(L.tile_cols, std::stoi(d.at("tile_w"))) << d.at("case_id");
    EXPECT_EQ(L.pixels_per_tile, std::stoll(d.at("pixels_per_tile"))) << d.at("case_id");
    EXPECT_EQ(L.clip_count, std::stoll(d.at("clip_limit_count"))) << d.at("case_id");
  }
}

TEST(ClaheLutTest, TileLutsMatchReferenceDebugDumps) {
  const auto cases = ReadCsv(kDir + "cases.csv");
  for (const std::string id : {"c01", "c07", "c11", "c15"}) {
    const auto it = std::find_if(cases.begin(), cases.end(), [&](const auto& c) { return c.at("case_id") == id; });
    ASSERT_NE(it, cases.end());
    const ClaheOptions o = OptionsFor(*it);
    const cv::Mat in = cv::imread(kDir + it->at("input_file"), cv::IMREAD_GRAYSCALE);
    const auto luts = ClaheTileLutsU8(in, o);
    const auto ref = ReadCsv(kDir + "debug/" + id + "_tile_luts.csv");
    ASSERT_EQ(ref.size(), luts.size()) << id;
    for (const auto& row : ref) {
      const int r = std::stoi(row.at("tile_row")) - 1, c = std::stoi(row.at("tile_col")) - 1;
      const auto& lut = luts[r * o.num_tiles[1] + c];
      for (int v = 0; v < 256; ++v) {
        ASSERT_EQ(lut[v], std::stoi(row.at("v" + std::to_string(v)))) << id << " tile " << r << "," << c << " v" << v;
      }
    }
  }
}

TEST(ClipHistogramTest, NeverExceedsClipAndKeepsTotal) {
  std::vector<int64_t> h = {100, 0, 0, 3, 50, 1, 0, 7};
  int64_t total = 0;
  for (auto v : h) total += v;
  ClipHistogram(h, 25);
  int64_t after = 0;
  for (auto v : h) {
    EXPECT_LE(v, 25);
    after += v;
  }
  EXPECT_EQ(after, total);
}

TEST(ClaheTest, Uint16OfScaledUint8MatchesScaledOutput) {
  const cv::Mat in8 = cv::imread(kDir + "inputs/uw_turbid_641x479.png", cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(in8.empty());
  cv::Mat in16;
  in8.convertTo(in16, CV_16U, 257.0);
  for (auto dist : {ClaheDistribution::kUniform, ClaheDistribution::kExponential, ClaheDistribution::kRayleigh}) {
    ClaheOptions o;
    o.distribution = dist;
    const cv::Mat out8 = Clahe(in8, o);
    const cv::Mat out16 = Clahe(in16, o);
    ASSERT_EQ(out16.type(), CV_16UC1);
    cv::Mat scaled, out16s, diff;
    out8.convertTo(scaled, CV_32S, 257.0);
    out16.convertTo(out16s, CV_32S);
    cv::absdiff(scaled, out16s, diff);
    double max_diff = 0;
    cv::minMaxLoc(diff, nullptr, &max_diff);
    EXPECT_LE(max_diff, 257.0) << EnumToString(dist);
  }
}

TEST(ClaheTest, DoublePathCloseToUint8Path) {
  const cv::Mat in8 = cv::imread(kDir + "inputs/uw_reef_1280x720.png", cv::IMREAD_GRAYSCALE);
  cv::Mat in64, out64;
  in8.convertTo(in64, CV_64F, 1.0 / 255.0);
  ClaheOptions o;
  const cv::Mat out8 = Clahe(in8, o);
  Clahe(in64, o).convertTo(out64, CV_64F, 255.0);
  cv::Mat ref64, diff;
  out8.convertTo(ref64, CV_64F);
  cv::absdiff(ref64, out64, diff);
  EXPECT_LT(cv::mean(diff)[0], 0.6);
}

TEST(ClaheTest, RejectsBadInput) {
  EXPECT_THROW(Clahe(cv::Mat(1, 10, CV_8UC1, cv::Scalar(3)), ClaheOptions{}), InputError);
  EXPECT_THROW(Clahe(cv::Mat(10, 10, CV_8UC3), ClaheOptions{}), InputError);
  ClaheOptions o;
  o.clip_limit = 2;
  EXPECT_THROW(Clahe(cv::Mat(10, 10, CV_8UC1, cv::Scalar(3)), o), InputError);
}

TEST(ClaheOptionsTest, CheckNamesKeyAndValue) {
  ClaheOptions o;
  EXPECT_TRUE(o.Check().ok());
  o.clip_limit = 1.5;
  EXPECT_NE(o.Check().message().find("clip_limit = 1.5"), std::string::npos) << o.Check().message();
  o = {};
  o.num_tiles = {1, 8};
  EXPECT_NE(o.Check().message().find("num_tiles"), std::string::npos);
  o = {};
  o.distribution = ClaheDistribution::kRayleigh;
  o.alpha = 0;
  EXPECT_NE(o.Check().message().find("alpha = 0"), std::string::npos);
  o = {};
  o.nbins = 1;
  EXPECT_NE(o.Check().message().find("nbins = 1"), std::string::npos);
}

}  // namespace
}  // namespace reefmesh
