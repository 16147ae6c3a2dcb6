"""mmplan: multi-modal (walk/fly) energy-optimal planning for legged-aerial robots."""
