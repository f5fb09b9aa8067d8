// From log-likelihoods over places to a location answer (top-1 or posterior), new-place
// probability and top-k matches.
//
// The FAB-MAP posterior over places is very peaked, so the posterior answer tempers it: weights
// exp(temperature * (log p(Z|L) - max)). The building and floor with the most tempered mass win;
// the position is the weighted mean of that floor's `position_places` most likely places.
#pragma once

#include <vector>

#include "core/place_database.h"
#include "core/site_model.h"

namespace fabloc {

struct AnswerOptions {
  double temperature = 0.1;
  int position_places = 5;
  double new_place_prior = 0.1;
};

// `log_likelihoods` has one entry per database entry (places, then samples).
LocalizeResult MakeAnswer(const PlaceDatabase& places, const std::vector<double>& log_likelihoods,
                          AnswerMode mode, const AnswerOptions& options, int top_k);

}  // namespace fabloc
