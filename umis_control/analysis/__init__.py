"""Analysis of runs without ROS: the seed's tables (001 chapter 10) from recorded signals."""
from .tables import SEED, MoveTables, move_tables, max_x_deviation

__all__ = ['SEED', 'MoveTables', 'move_tables', 'max_x_deviation']
