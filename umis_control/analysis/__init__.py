"""Analysis of runs without ROS: the seed's tables (001 chapter 10) from recorded signals."""
from .tables import SEED, MoveTables, load_seed_results, max_x_deviation, move_tables

__all__ = ['SEED', 'load_seed_results', 'MoveTables', 'move_tables', 'max_x_deviation']
