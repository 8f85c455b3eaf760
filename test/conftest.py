import os
import sys

# keep test traffic off other ROS graphs on this machine
os.environ.setdefault('ROS_DOMAIN_ID', '57')
os.environ.setdefault('ROS_LOCALHOST_ONLY', '1')
sys.path.insert(0, os.path.dirname(__file__))   # test helpers (pins) import as modules
