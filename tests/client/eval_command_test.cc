// `fabloc eval` as a user runs it (the real CLI on slices of the bundled UJIIndoorLoc data): every
// parameter the model carries is fitted on the training file alone, so the model file written by
// --save-model does not change when the test file does, and changes when the training file does.
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace fabloc
