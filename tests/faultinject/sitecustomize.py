"""Started by Python in every process whose PYTHONPATH holds this folder (gaitlab's crash tests only):
installs the faults the environment asks for (see gaitlab_faultinject)."""

import gaitlab_faultinject

gaitlab_faultinject.install()
