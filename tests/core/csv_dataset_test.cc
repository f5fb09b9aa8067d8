// Tests for the UJIIndoorLoc CSV loader: real files (plain and gzip), the bundled data set, and
// one error per kind of malformed input, each naming the file, line and column.
#include "core/csv_dataset.h"

#include <unistd.h>
#include <zlib.h>

#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/features.h"

namespace fabloc {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "/csv_dataset_test_" + std::to_string(::getpid()) + "_" + name;
}

void WritePlain(const std::string& path, const std::string& content) {
  std::ofstream out(path, std::ios::binary);
  out << content;
  ASSERT_TRUE(out.good()) << path;
}

void WriteGzip(const std::string& path, const std::string& content) {
  gzFile f = gzopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr) << path;
  ASSERT_EQ(gzwrite(f, content.data(), static_cast<unsigned>(content.size())), static_cast<int>(content.size()));
  ASSERT_EQ(gzclose(f), Z_OK);
}

std::vector<std::string> Split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, sep)) out.push_back(field);
  if (!line.empty() && line.back() == sep) out.emplace_back();
  return out;
}

MATCHER_P2(IsReading, bssid, rssi, "") { return arg.bssid == bssid && arg.rssi_dbm == rssi; }

const char kSmall[] =
    "\"WAP001\",\"WAP002\",\"WAP003\",LONGITUDE,LATITUDE,FLOOR,BUILDINGID,SPACEID,RELATIVEPOSITION,USERID,PHONEID,"
    "TIMESTAMP\r\n"
    "-45,100,-97.5,-7541.2643,4864920.7782,2,1,106,2,7,23,1371713733\r\n"
    "100,100,0,-7300.5,4864800.25,0,2,1,1,0,13,1371713734\r\n";

TEST(CsvDatasetTest, ParsesPlainFileWithQuotedHeaderAndCrlf) {
  std::string path = TempPath("small.csv");
  WritePlain(path, kSmall);
  StatusOr<std::vector<LabelledScan>> scans = LoadUjiCsvFile(path);
  ASSERT_TRUE(scans.ok()) << scans.status().ToString();
  ASSERT_EQ(scans->size(), 2u);
  const LabelledScan& a = (*scans)[0];
  EXPECT_THAT(a.readings, ElementsAre(IsReading("WAP001", -45.0), IsReading("WAP003", -97.5)));
  EXPECT_EQ(a.location.x, -7541.2643);
  EXPECT_EQ(a.location.y, 4864920.7782);
  EXPECT_EQ(a.location.floor, 2);
  EXPECT_EQ(a.location.building, 1);
  EXPECT_EQ(a.user_id, 7);
  EXPECT_EQ(a.phone_id, 23);
  EXPECT_EQ(a.timestamp, 1371713733);
  const LabelledScan& b = (*scans)[1];
  EXPECT_THAT(b.readings, ElementsAre(IsReading("WAP003", 0.0)));
  EXPECT_EQ(b.location.building, 2);
  EXPECT_EQ(b.location.floor, 0);
  EXPECT_EQ(b.user_id, 0);
  std::remove(path.c_str());
}

// Files are streamed in chunks of 1 MiB (inflated or read): rows that straddle chunks, CRLF
// endings, trailing blank lines and a gzip file of two members must read exactly as the text does
// in memory.
TEST(CsvDatasetTest, StreamedFilesReadLikeTheTextInMemory) {
  std::string text;
  for (int c = 0; c < 2000; ++c) text += "WAP" + std::to_string(c) + ",";
  text += "LONGITUDE,LATITUDE,FLOOR,BUILDINGID,USERID,PHONEID,TIMESTAMP\r\n";
  for (int row = 0; row < 400; ++row) {
    for (int c = 0; c < 2000; ++c) {
      text += (c * 7 + row) % 97 == 0 ? std::to_string(-30 - (c + row) % 70) : std::string("100");
      text += ',';
    }
    text += std::to_string(row * 0.5) + ",4864800," + std::to_string(row % 4) + ",1," +
            std::to_string(row % 9) + ",3," + std::to_string(1371713733 + row) + "\r\n";
  }
  text += "\r\n\n";
  ASSERT_GT(text.size(), 3u << 20) << "spans several chunks";
  StatusOr<std::vector<LabelledScan>> expected = ParseUjiCsv(text, "memory");
  ASSERT_TRUE(expected.ok()) << expected.status().ToString();
  ASSERT_EQ(expected->size(), 400u);
  const std::string plain = TempPath("wide.csv");
  const std::string gzip = TempPath("wide.csv.gz");
  WritePlain(plain, text);
  const size_t half = text.size() / 2 + 12345;
  WriteGzip(gzip, text.substr(0, half));
  {
    const std::string second = TempPath("wide-2.csv.gz");
    WriteGzip(second, text.substr(half));
    std::ifstream in(second, std::ios::binary);
    std::ofstream out(gzip, std::ios::binary | std::ios::app);
    out << in.rdbuf();
    std::remove(second.c_str());
  }
  for (const std::string& path : {plain, gzip}) {
    StatusOr<std::vector<LabelledScan>> scans = LoadUjiCsvFile(path);
    ASSERT_TRUE(scans.ok()) << path << ": " << scans.status().ToString();
    ASSERT_EQ(scans->size(), expected->size()) << path;
    for (size_t i = 0; i < scans->size(); ++i) {
      const LabelledScan& a = (*scans)[i];
      const LabelledScan& b = (*expected)[i];
      ASSERT_EQ(a.readings.size(), b.readings.size()) << path << " row " << i;
      for (size_t r = 0; r < a.readings.size(); ++r) {
        EXPECT_EQ(a.readings[r].bssid, b.readings[r].bssid);
        EXPECT_EQ(a.readings[r].rssi_dbm, b.readings[r].rssi_dbm);
      }
      EXPECT_EQ(a.location.x, b.location.x);
      EXPECT_EQ(a.user_id, b.user_id);
      EXPECT_EQ(a.timestamp, b.timestamp);
    }
    std::remove(path.c_str());
  }
}

TEST(CsvDatasetTest, GzipFileParsesLikePlainFile) {
  std::string path = TempPath("small.csv.data");  // detection is by content, not by name
  WriteGzip(path, kSmall);
  StatusOr<std::string> text = ReadMaybeGzipFile(path);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  EXPECT_EQ(*text, kSmall);
  StatusOr<std::vector<LabelledScan>> scans = LoadUjiCsvFile(path);
  ASSERT_TRUE(scans.ok()) << scans.status().ToString();
  ASSERT_EQ(scans->size(), 2u);
  EXPECT_THAT((*scans)[0].readings, ElementsAre(IsReading("WAP001", -45.0), IsReading("WAP003", -97.5)));
  EXPECT_EQ((*scans)[1].location.x, -7300.5);
  std::remove(path.c_str());
}

TEST(CsvDatasetTest, ColumnsInAnyOrderAndOptionalColumnsDefault) {
  StatusOr<std::vector<LabelledScan>> scans = ParseUjiCsv(
      "BUILDINGID,WAPb,FLOOR,LATITUDE,WAPa,LONGITUDE\n"
      "1,-60,3,20.5,-70,10.25\n"
      "\n\n",
      "order.csv");
  ASSERT_TRUE(scans.ok()) << scans.status().ToString();
  ASSERT_EQ(scans->size(), 1u);
  const LabelledScan& s = (*scans)[0];
  EXPECT_THAT(s.readings, ElementsAre(IsReading("WAPb", -60.0), IsReading("WAPa", -70.0)));
  EXPECT_EQ(s.location.building, 1);
  EXPECT_EQ(s.location.floor, 3);
  EXPECT_EQ(s.location.x, 10.25);
  EXPECT_EQ(s.location.y, 20.5);
  EXPECT_EQ(s.user_id, -1);
  EXPECT_EQ(s.phone_id, -1);
  EXPECT_EQ(s.timestamp, 0);
}

TEST(CsvDatasetTest, LastLineWithoutNewlineIsParsed) {
  StatusOr<std::vector<LabelledScan>> scans =
      ParseUjiCsv("WAP1,LONGITUDE,LATITUDE,FLOOR,BUILDINGID\n-50,1,2,0,0\n-40,3,4,1,0", "t.csv");
  ASSERT_TRUE(scans.ok()) << scans.status().ToString();
  ASSERT_EQ(scans->size(), 2u);
  EXPECT_EQ((*scans)[1].location.x, 3.0);
  EXPECT_THAT((*scans)[1].readings, ElementsAre(IsReading("WAP1", -40.0)));
}

struct MalformedCase {
  const char* name;
  const char* text;
  const char* expected;  // a substring of the message
};

class CsvMalformedTest : public ::testing::TestWithParam<MalformedCase> {};

TEST_P(CsvMalformedTest, NamesFileLineAndColumn) {
  const MalformedCase& c = GetParam();
  StatusOr<std::vector<LabelledScan>> scans = ParseUjiCsv(c.text, "trainingData.csv");
  ASSERT_FALSE(scans.ok());
  EXPECT_EQ(scans.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(scans.status().message(), HasSubstr(c.expected));
}

constexpr char kHead[] = "WAP001,WAP002,LONGITUDE,LATITUDE,FLOOR,BUILDINGID\n";
#define ROWS(rows) "WAP001,WAP002,LONGITUDE,LATITUDE,FLOOR,BUILDINGID\n-50,100,1,2,0,0\n" rows

INSTANTIATE_TEST_SUITE_P(
    AllKinds, CsvMalformedTest,
    ::testing::Values(
        MalformedCase{"NotANumber", ROWS("-50,abc,1,2,0,0\n"),
                      "trainingData.csv line 3 column WAP002: \"abc\" is not a number"},
        MalformedCase{"EmptyField", ROWS("-50,,1,2,0,0\n"), "trainingData.csv line 3 column WAP002: \"\" is not a number"},
        MalformedCase{"TooFewFields", ROWS("-50,100,1,2,0\n"),
                      "trainingData.csv line 3 column BUILDINGID: missing: the row has 5 fields, the header 6"},
        MalformedCase{"TooManyFields", ROWS("-50,100,1,2,0,0,7\n"), "trainingData.csv line 3 column 7: extra field"},
        MalformedCase{"NaN", ROWS("-50,100,nan,2,0,0\n"),
                      "trainingData.csv line 3 column LONGITUDE: \"nan\" is not a finite number"},
        MalformedCase{"Inf", ROWS("-50,100,1,-inf,0,0\n"),
                      "trainingData.csv line 3 column LATITUDE: \"-inf\" is not a finite number"},
        MalformedCase{"RssiTooWeak", ROWS("-151,100,1,2,0,0\n"), "trainingData.csv line 3 column WAP001: \"-151\" is out of range"},
        MalformedCase{"RssiPositive", ROWS("5,100,1,2,0,0\n"), "trainingData.csv line 3 column WAP001: \"5\" is out of range"},
        MalformedCase{"RssiNaN", ROWS("NaN,100,1,2,0,0\n"), "trainingData.csv line 3 column WAP001: \"NaN\" is not a finite"},
        MalformedCase{"FractionalFloor", ROWS("-50,100,1,2,1.5,0\n"),
                      "trainingData.csv line 3 column FLOOR: \"1.5\" is not an integer"},
        MalformedCase{"HugeBuilding", ROWS("-50,100,1,2,0,99999999999\n"),
                      "trainingData.csv line 3 column BUILDINGID: \"99999999999\" is out of range"},
        MalformedCase{"EmptyRowInTheMiddle", ROWS("\n-50,100,1,2,0,0\n"), "trainingData.csv line 3 column WAP001: empty row"},
        MalformedCase{"EmptyFile", "", "trainingData.csv line 1: empty file"},
        MalformedCase{"HeaderOnly", kHead, "trainingData.csv line 2: no data rows"},
        MalformedCase{"MissingLatitude", "WAP001,LONGITUDE,FLOOR,BUILDINGID\n-50,1,0,0\n",
                      "trainingData.csv line 1 column LATITUDE: required column is missing"},
        MalformedCase{"MissingBuilding", "WAP001,LONGITUDE,LATITUDE,FLOOR\n-50,1,2,0\n",
                      "trainingData.csv line 1 column BUILDINGID: required column is missing"},
        MalformedCase{"NoWapColumn", "LONGITUDE,LATITUDE,FLOOR,BUILDINGID\n1,2,0,0\n",
                      "trainingData.csv line 1: the header has no access point column"},
        MalformedCase{"DuplicateColumn", "WAP001,WAP001,LONGITUDE,LATITUDE,FLOOR,BUILDINGID\n-50,-50,1,2,0,0\n",
                      "trainingData.csv line 1 column WAP001: the column appears twice"}),
    [](const ::testing::TestParamInfo<MalformedCase>& info) { return std::string(info.param.name); });

TEST(CsvDatasetTest, MissingFileIsNotFoundNamingThePath) {
  std::string path = TempPath("does-not-exist.csv");
  StatusOr<std::vector<LabelledScan>> scans = LoadUjiCsvFile(path);
  ASSERT_FALSE(scans.ok());
  EXPECT_EQ(scans.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(scans.status().message(), HasSubstr(path));
}

TEST(CsvDatasetTest, ErrorsInAFileNameThePath) {
  std::string path = TempPath("bad.csv.gz");
  WriteGzip(path, ROWS("-50,x,1,2,0,0\n"));
  StatusOr<std::vector<LabelledScan>> scans = LoadUjiCsvFile(path);
  ASSERT_FALSE(scans.ok());
  EXPECT_THAT(scans.status().message(), HasSubstr(path + " line 3 column WAP002: \"x\" is not a number"));
  std::remove(path.c_str());
}

TEST(CsvDatasetTest, CorruptAndTruncatedGzipAreErrorsNamingThePath) {
  std::string good = TempPath("good.gz");
  std::string content;
  for (int i = 0; i < 2000; ++i) content += std::string(kHead);
  WriteGzip(good, content);
  std::ifstream in(good, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 40u);

  std::string truncated = TempPath("truncated.gz");
  WritePlain(truncated, bytes.substr(0, bytes.size() / 2));
  StatusOr<std::string> t = ReadMaybeGzipFile(truncated);
  ASSERT_FALSE(t.ok());
  EXPECT_THAT(t.status().message(), HasSubstr(truncated));

  std::string corrupt = TempPath("corrupt.gz");
  std::string garbled = bytes;
  for (size_t i = 12; i < garbled.size() - 8; ++i) garbled[i] = static_cast<char>(garbled[i] ^ 0x5a);
  WritePlain(corrupt, garbled);
  StatusOr<std::string> c = ReadMaybeGzipFile(corrupt);
  ASSERT_FALSE(c.ok());
  EXPECT_THAT(c.status().message(), HasSubstr(corrupt));

  for (const std::string& p : {good, truncated, corrupt}) std::remove(p.c_str());
}

// The bundled data set: expectations come from the raw text, split here independently.
TEST(CsvDatasetTest, LoadsBundledUjiIndoorLoc) {
  const std::string path = FABLOC_SOURCE_DIR "/data/ujiindoorloc-training.csv.gz";
  StatusOr<std::string> text = ReadMaybeGzipFile(path);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  std::vector<std::string> lines = Split(*text, '\n');
  while (!lines.empty() && lines.back().empty()) lines.pop_back();
  ASSERT_GT(lines.size(), 2u);
  std::vector<std::string> header = Split(lines[0], ',');
  std::vector<size_t> wap_columns;
  std::map<std::string, size_t> column_of;
  for (size_t i = 0; i < header.size(); ++i) {
    column_of[header[i]] = i;
    if (header[i].rfind("WAP", 0) == 0) wap_columns.push_back(i);
  }
  EXPECT_EQ(wap_columns.size(), 520u);

  std::set<std::string> heard;
  size_t total_readings = 0;
  for (size_t l = 1; l < lines.size(); ++l) {
    std::vector<std::string> fields = Split(lines[l], ',');
    for (size_t c : wap_columns) {
      if (std::stod(fields[c]) != 100.0) {
        heard.insert(header[c]);
        ++total_readings;
      }
    }
  }

  StatusOr<std::vector<LabelledScan>> scans = LoadUjiCsvFile(path);
  ASSERT_TRUE(scans.ok()) << scans.status().ToString();
  ASSERT_EQ(scans->size(), 19937u);
  ASSERT_EQ(scans->size(), lines.size() - 1);
  size_t parsed_readings = 0;
  for (const LabelledScan& s : *scans) parsed_readings += s.readings.size();
  EXPECT_EQ(parsed_readings, total_readings);
  Vocabulary vocabulary = VocabularyFromScans(*scans);
  EXPECT_EQ(std::set<std::string>(vocabulary.bssids().begin(), vocabulary.bssids().end()), heard);
  EXPECT_LE(vocabulary.size(), 520u);

  for (size_t row : {size_t{0}, scans->size() - 1}) {
    SCOPED_TRACE("row " + std::to_string(row));
    std::vector<std::string> fields = Split(lines[row + 1], ',');
    ASSERT_EQ(fields.size(), header.size());
    std::vector<Reading> expected;
    for (size_t c : wap_columns) {
      double v = std::stod(fields[c]);
      if (v != 100.0) expected.push_back(Reading{header[c], v});
    }
    const LabelledScan& s = (*scans)[row];
    ASSERT_EQ(s.readings.size(), expected.size());
    for (size_t i = 0; i < expected.size(); ++i) {
      EXPECT_EQ(s.readings[i].bssid, expected[i].bssid);
      EXPECT_EQ(s.readings[i].rssi_dbm, expected[i].rssi_dbm);
    }
    EXPECT_EQ(s.location.x, std::stod(fields[column_of.at("LONGITUDE")]));
    EXPECT_EQ(s.location.y, std::stod(fields[column_of.at("LATITUDE")]));
    EXPECT_EQ(s.location.floor, std::stoi(fields[column_of.at("FLOOR")]));
    EXPECT_EQ(s.location.building, std::stoi(fields[column_of.at("BUILDINGID")]));
    EXPECT_EQ(s.user_id, std::stoi(fields[column_of.at("USERID")]));
    EXPECT_EQ(s.phone_id, std::stoi(fields[column_of.at("PHONEID")]));
    EXPECT_EQ(s.timestamp, std::stoll(fields[column_of.at("TIMESTAMP")]));
  }
}

}  // namespace
}  // namespace fabloc
