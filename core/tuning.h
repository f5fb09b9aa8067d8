// Choosing PzGe and PzGne, the posterior answer's settings and the accuracy radii on held-out data.
//
// Training users are held out whole (by USERID, else PHONEID; evaluation.h; WiFine's USERID is the
// trajectory), a model is built from the rest, and detector settings are scored on the held-out
// scans: building-and-floor accuracy first, then the mean error of the right answers, with FAB-MAP's
// own answer (the posterior without fingerprint evidence, or top-1). The posterior answer's
// decision (fingerprint weight, temperature) and position (position temperature, places averaged,
// shares of the voters' and the raw-RSSI kNN positions, the kNN answer's RSSI shift range, then the
// weight of the raw-RSSI kNN floor vote) are then fitted at that detector on that fold and on a second one holding out other users, and
// the accuracy radii of both answers calibrated on those folds and two more (accuracy_calibration.h),
// so that they follow most of the site's users; the new-place probability is fitted on a model
// trained without one of the site's floors. On a large site the detector lattice is scored on
// a share of the first fold's held-out scans (it dominated the training time). The
// paper's full grid spans ln PzGe -0.01..-4 and ln PzGne -2..-8 in steps of 0.05; the fast default
// searches that lattice coarse-to-fine.
#pragma once

#include <vector>

#include "core/answer.h"
#include "core/evaluation.h"
#include "core/site_model.h"

namespace fabloc {

struct TuningResult {
  DetectorParams detector;
  AnswerOptions answer;
  EvalMetrics metrics;          // on the held-out scans, at the chosen setting
  size_t points_evaluated = 0;  // detector settings scored
  size_t held_out_scans = 0;    // scored, over every fold
  std::vector<TuningPoint> surface;  // every detector setting scored, in lattice order
};

// Tunes with options.tune (kFast or kGrid). When the scans cannot be split (a single user and phone
// and too few scans), returns the default DetectorParams with points_evaluated == 0.
// The answer's accuracy radii (answer.h) are calibrated on the same held-out scans.
StatusOr<TuningResult> TuneDetector(const std::vector<LabelledScan>& scans, const TrainOptions& options);

// `answer` with its accuracy radii calibrated on one fold of held-out training users at a given
// detector (for models trained without tuning). Unchanged when the scans cannot be split or the
// held-out fold cannot be trained.
StatusOr<AnswerOptions> CalibrateAnswer(const std::vector<LabelledScan>& scans, const TrainOptions& options,
                                        const DetectorParams& detector, const AnswerOptions& answer);

}  // namespace fabloc
