// The resampling MIS weights of the reuse passes, in one place (docs/rtxdi-notes.md, "Bias
// correction"). Three schemes, each used where its cost fits:
//  - generalized balance heuristic per candidate (Lin et al. 2022, "Generalized resampled
//    importance sampling", eq. 9 with confidence weights M): m_i(y) = M_i q_i(y) / sum_j M_j q_j(y),
//    one target evaluation per (candidate, domain) pair: temporal reuse and spatial reuse with
//    few neighbours;
//  - pairwise MIS (Bitterli 2022, dissertation ch. 9.1.3; RTXDI_DISpatialResamplingWithPairwiseMIS):
//    each neighbour is weighed against the canonical (centre) domain only, 2 evaluations per pair;
//  - MIS after selection (RTXDI's pi / piSum): only the selected sample's targets over the
//    domains, for many neighbours (the disocclusion boost) and the fused pass.
// The weights are doubles: a confidence M up to 2^20 times a target of 1e30 must not overflow.
#pragma once

namespace restir {
namespace mis {

// own / total, 0 where no domain can produce the sample (total not positive, or NaN).
inline double balance(double own, double total) { return total > 0.0 ? own / total : 0.0; }

// Generalized balance heuristic of one candidate: add every domain's M q(y), marking the
// candidate's own domain; weight() is then its m_i(y).
struct BalanceSum {
    double total = 0.0;
    double own = 0.0;
    void add(double m, double q, bool is_own) {
        const double mq = m * q;
        total += mq;
        if (is_own) own = mq;
    }
    double weight() const { return balance(own, total); }
};

// Pairwise MIS for neighbour n of k (requested) neighbours against the canonical domain c:
//  - the neighbour's own sample y_n gets k M_n p_n(y_n) / (k M_n p_n(y_n) + M_c p_c(y_n));
//  - the canonical sample y_c keeps 1 - k M_n p_n(y_c) / (k M_n p_n(y_c) + M_c p_c(y_c)) of this
//    pair (the caller sums these over the neighbours).
struct PairwiseWeights {
    double neighbour;  // MIS weight of y_n
    double canonical;  // this pair's share of y_c's weight
};
inline PairwiseWeights pairwise(double k, double m_n, double pn_yn, double pc_yn, double pn_yc, double m_c,
                                double pc_yc) {
    const double own_n = k * m_n * pn_yn;
    const double own_c = k * m_n * pn_yc;
    return {balance(own_n, own_n + m_c * pc_yn), 1.0 - balance(own_c, own_c + m_c * pc_yc)};
}

// MIS after selection: pi = the selected sample's target in the domain it came from, pi_sum =
// sum over domains of M p(y); the reservoir is finalised with (pi, pi_sum).
struct SelectionMis {
    double pi = 0.0;
    double pi_sum = 0.0;
    // The centre domain, whose target of the selected sample is p_center.
    SelectionMis(double p_center, double m_center, bool center_selected)
        : pi(center_selected ? p_center : 0.0), pi_sum(p_center * m_center) {}
    void add(double p, double m, bool selected) {
        pi_sum += p * m;
        if (selected) pi = p;
    }
};

}  // namespace mis
}  // namespace restir
