description: "The paper's sdp (sdp_paper.yaml) with the load-balancing term beside its router."
base: sdp_paper.yaml
policy: {optim: {router_balance_weight: 0.01}}
