// `fabloc eval` as a user runs it (the real CLI on slices of the bundled UJIIndoorLoc data): every
// parameter the model carries is fitted on the training file alone, so the model file written by
// --save-model does not change when the test file does, and changes when the training file does.
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/testing/file_contents.h"
#include "tests/testing/run_command.h"
#include "tests/testing/server_process.h"
#include "tests/testing/uji_subset.h"

namespace fabloc {
namespace {

class EvalCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    train_ = work_.path() + "/train.csv";
    ASSERT_TRUE(testing::WriteUjiSubset(train_, 1500));
  }

  // A tuned `fabloc eval` of `train` on `test`, writing its model to `model`.
  testing::CommandResult Eval(const std::string& train, const std::string& test, const std::string& model,
                              const std::string& epoch = "1700000000") {
    return testing::RunCommand(
        {FABLOC_CLI_BIN, "eval", "--train", train, "--test", test, "--save-model", model, "--json"}, "",
        {{"SOURCE_DATE_EPOCH", epoch}});
  }

  testing::ScopedTempDir work_{"fabloc-eval-command"};
  std::string train_;
};

TEST_F(EvalCommandTest, ModelFileDependsOnTheTrainingFileOnly) {
  const std::string test_a = work_.path() + "/test_a.csv", test_b = work_.path() + "/test_b.csv";
  ASSERT_TRUE(testing::WriteUjiSubset(test_a, 150, 1500));
  ASSERT_TRUE(testing::WriteUjiSubset(test_b, 150, 1650));
  const std::string model_a = work_.path() + "/a.fabloc", model_b = work_.path() + "/b.fabloc";
  const testing::CommandResult a = Eval(train_, test_a, model_a);
  ASSERT_EQ(a.exit_code, 0) << a;
  const testing::CommandResult b = Eval(train_, test_b, model_b);
  ASSERT_EQ(b.exit_code, 0) << b;
  EXPECT_NE(a.out, b.out) << "two test files, the same metrics: the comparison below would prove nothing";
  const std::string bytes_a = testing::FileContents(model_a);
  ASSERT_FALSE(bytes_a.empty());
  EXPECT_TRUE(bytes_a == testing::FileContents(model_b)) << "the model trained on one training file changed with the test file";

  // The same test file, another training file: another model (the bytes are not a constant).
  const std::string other_train = work_.path() + "/other_train.csv", model_c = work_.path() + "/c.fabloc";
  ASSERT_TRUE(testing::WriteUjiSubset(other_train, 1500, 300));
  const testing::CommandResult c = Eval(other_train, test_a, model_c);
  ASSERT_EQ(c.exit_code, 0) << c;
  EXPECT_FALSE(bytes_a == testing::FileContents(model_c));
}

TEST_F(EvalCommandTest, BadSourceDateEpochOrKnnModelIsRefusedByName) {
  const std::string test = work_.path() + "/test.csv", model = work_.path() + "/m.fabloc";
  ASSERT_TRUE(testing::WriteUjiSubset(test, 50, 1500));
  const testing::CommandResult bad = Eval(train_, test, model, "yesterday");
  EXPECT_EQ(bad.exit_code, 1) << bad;
  EXPECT_NE(bad.err.find("SOURCE_DATE_EPOCH"), std::string::npos) << bad;
  const testing::CommandResult knn = testing::RunCommand(
      {FABLOC_CLI_BIN, "eval", "--train", train_, "--test", test, "--method", "knn", "--save-model", model});
  EXPECT_EQ(knn.exit_code, 2) << knn;
  EXPECT_NE(knn.err.find("--save-model"), std::string::npos) << knn;
  EXPECT_TRUE(testing::FileContents(model).empty()) << "no model file is written on a refusal";
}

// --track-by keys the tracks more coarsely: "time" takes every test scan as one log (two walkers
// who walked at the same time then share its tracks, as under a phone id they shared), "phone"
// merges only the users of one phone. The scans scored are the same, so the single-scan figures do
// move (but for rounding); only the tracks do.
TEST_F(EvalCommandTest, TrackByMergesWalkersIntoOneLogOfTheSameScans) {
  // Two walkers (phones 18 and 3) of the bundled data, the second's clock moved onto the first's.
  const std::string test = work_.path() + "/test.csv", overlapping = work_.path() + "/overlapping.csv";
  ASSERT_TRUE(testing::WriteUjiSubset(test, 200, 1500));
  std::istringstream in(testing::FileContents(test));
  std::ofstream out(overlapping);
  std::string line;
  std::vector<std::string> header;
  size_t user_column = 0, time_column = 0;
  int moved = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream row(line);
    for (std::string cell; std::getline(row, cell, ',');) cells.push_back(cell);
    if (header.empty()) {
      header = cells;
      for (size_t i = 0; i < header.size(); ++i) {
        if (header[i] == "USERID") user_column = i;
        if (header[i] == "TIMESTAMP") time_column = i;
      }
    } else if (cells.size() == header.size() && cells[user_column] == "5") {
      cells[time_column] = std::to_string(std::stoll(cells[time_column]) + 20'966);
      ++moved;
    }
    for (size_t i = 0; i < cells.size(); ++i) out << (i ? "," : "") << cells[i];
    out << "\n";
  }
  out.close();
  ASSERT_GT(moved, 20) << "the subset no longer holds user 5's walk";
  // Walks enough around the test rows that the fit keeps a filter to restart.
  const std::string tracking_train = work_.path() + "/tracking_train.csv";
  ASSERT_TRUE(testing::WriteUjiTrackingTrainingSet(tracking_train));
  const std::string model = work_.path() + "/m.fabloc";
  auto run = [&](std::vector<std::string> extra) {
    std::vector<std::string> argv = {FABLOC_CLI_BIN, "eval",  "--train", tracking_train,
                                     "--test",       overlapping, "--track", "--json"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    const testing::CommandResult r = testing::RunCommand(argv);
    EXPECT_EQ(r.exit_code, 0) << r;
    return r.exit_code == 0 ? nlohmann::json::parse(r.out) : nlohmann::json::object();
  };
  const nlohmann::json walkers = run({"--save-model", model});
  const nlohmann::json by_phone = run({"--model", model, "--track-by", "phone"});
  const nlohmann::json one_log = run({"--model", model, "--track-by", "time"});
  ASSERT_TRUE(walkers.contains("tracks") && by_phone.contains("tracks") && one_log.contains("tracks"));
  EXPECT_EQ(walkers["track_by"], "phone-user");
  EXPECT_EQ(one_log["track_by"], "time");
  EXPECT_EQ(by_phone["tracks"], walkers["tracks"]) << "each phone here had one user";
  EXPECT_LT(one_log["tracks"].get<int>(), walkers["tracks"].get<int>());
  EXPECT_GT(one_log["track_resets"].get<int>(), walkers["track_resets"].get<int>())
      << "the other walker's scans in one log must restart the filter";
  // Summed in another order (the tracks'): equal but for the last bits.
  EXPECT_NEAR(one_log["single_scan_mean_error_m"].get<double>(), walkers["single_scan_mean_error_m"].get<double>(),
              1e-9);
  EXPECT_EQ(one_log["test_scans"], walkers["test_scans"]);

  const testing::CommandResult untracked =
      testing::RunCommand({FABLOC_CLI_BIN, "eval", "--train", train_, "--test", test, "--track-by", "time"});
  EXPECT_EQ(untracked.exit_code, 2) << untracked;
  EXPECT_NE(untracked.err.find("--track-by"), std::string::npos) << untracked;
}

}  // namespace
}  // namespace fabloc
