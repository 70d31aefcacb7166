"""The examples: the SBFT generator imports the competition API, only while it runs."""

collect_ignore = ["sbft_random_generator.py"]
