"""Label tables of public datasets, mapped onto the SkyEye FV and BEV classes (one owner each)."""
