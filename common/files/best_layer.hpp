// The layer tie-break (SPEC §6, §8): among the layers offered in ascending order k, the
// one with the highest value; ties → the lowest k. The DP's selectors of V(x̂', q', ≤j)
// (synth/dp/successor_values.cpp), a fixed policy's controller layers (controller_layers in
// synth/dp/slot_layout.cpp: the DP's policy evaluation and the progress policy), the
// controller's layer after a step (verify/refined_controller.cpp) and the initial decision
// (common/files/policy_table.cpp) all use this one rule, so that the layer the controller runs
// is the one whose value the bound counted. With no layer offered, layer = -1 and value = 0
// (the DP's "no layer present": failure).
#pragma once

namespace mlsr {

struct BestLayer {
  int layer = -1;
  double value = 0.0;
  // Offer layer k (call in ascending k) with its value; replaces the best only when strictly better.
  void offer(int k, double v) {
    if (layer < 0 || v > value) {
      layer = k;
      value = v;
    }
  }
};

}  // namespace mlsr
