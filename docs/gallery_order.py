"""Reading order of the example gallery (sphinx-gallery's ``within_subsection_order``)."""

ORDER = [
    "plot_pendulum_model.py",
    "plot_fuzzy_partition.py",
    "plot_compare_controllers.py",
    "plot_failure_map.py",
    "plot_validity_map.py",
    "plot_loop_analysis.py",
    "plot_gainsched_lqr.py",
    "plot_ferl_adaptive.py",
    "plot_rls_estimates.py",
    "plot_baselines.py",
    "plot_slung_load.py",
    "plot_train_tiny_bank.py",
    "plot_own_plant.py",
    "train_pendulum_ddpg.py",
]


class ReadingOrder:
    """Sort key: the files of :data:`ORDER` first, in that order, then the others by name."""

    def __init__(self, src_dir):
        self.src_dir = src_dir

    def __repr__(self):
        return "<ReadingOrder>"

    def __call__(self, filename):
        name = str(filename).rsplit("/", 1)[-1]
        return (ORDER.index(name), "") if name in ORDER else (len(ORDER), name)
