//! The discrete Gauss rules of the hierarchical evaluation's inside sums.

/// The discrete Gauss rule of `nodes` points for the sum of a function over the n points
/// t = 0, 1, …, n − 1: (t_q, w_q) with Σ w_q f(t_q) = Σ_t f(t) for every polynomial f of degree
/// below 2·nodes. Its nodes are the eigenvalues of the Jacobi matrix of the discrete Chebyshev
/// (Gram) polynomials, α_k = (n − 1)/2 and β_k = k²(n² − k²)/(4(4k² − 1)), and the weights n
/// times the squared first components of the eigenvectors (Golub and Welsch). Where n ≤ nodes,
/// the points themselves with weight 1: the exact sum.
pub fn discrete_gauss(n: usize, nodes: usize) -> Vec<(f64, f64)> {
    if n <= nodes {
        return (0..n).map(|t| (t as f64, 1.0)).collect();
    }
    let nf = n as f64;
    let jacobi = nalgebra::DMatrix::from_fn(nodes, nodes, |r, c| {
        if r == c {
            0.5 * (nf - 1.0)
        } else if r.abs_diff(c) == 1 {
            let k = r.max(c) as f64;
            (k * k * (nf * nf - k * k) / (4.0 * (4.0 * k * k - 1.0))).sqrt()
        } else {
            0.0
        }
    });
    let eigen = nalgebra::SymmetricEigen::new(jacobi);
    let mut rule: Vec<(f64, f64)> = (0..nodes)
        .map(|q| {
            let v = eigen.eigenvectors[(0, q)];
            (eigen.eigenvalues[q], nf * v * v)
        })
        .collect();
    rule.sort_by(|a, b| a.0.total_cmp(&b.0));
    rule
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrete_gauss_sums_polynomials_of_degree_below_twice_its_nodes_exactly() {
        for n in [5usize, 8, 13, 16] {
            for nodes in [3usize, 4] {
                let rule = discrete_gauss(n, nodes);
                assert_eq!(rule.len(), nodes);
                for degree in 0..2 * nodes as i32 {
                    let exact: f64 = (0..n).map(|t| (t as f64).powi(degree)).sum();
                    let by_rule: f64 = rule.iter().map(|&(t, w)| w * t.powi(degree)).sum();
                    approx::assert_relative_eq!(by_rule, exact, max_relative = 1e-11);
                }
                // Nodes within the points' hull, weights positive.
                for &(t, w) in &rule {
                    assert!(
                        t > 0.0 && t < (n - 1) as f64 && w > 0.0,
                        "{n} {nodes}: {t} {w}"
                    );
                }
                // And not exact one degree higher (the test can fail).
                let d = 2 * nodes as i32;
                let exact: f64 = (0..n).map(|t| (t as f64).powi(d)).sum();
                let by_rule: f64 = rule.iter().map(|&(t, w)| w * t.powi(d)).sum();
                assert!((by_rule - exact).abs() > 1e-9 * exact);
            }
        }
    }

    #[test]
    fn discrete_gauss_of_few_points_is_the_points() {
        assert_eq!(
            discrete_gauss(3, 4),
            vec![(0.0, 1.0), (1.0, 1.0), (2.0, 1.0)]
        );
    }
}
